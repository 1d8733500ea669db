"""The ECU's on-board C99 core, mirroring the on-board Python function for function.

``include/`` and ``src/`` hold the hand-written C (the E2E CRC and counter, the CUSUM,
isolation, the truck model, the driveline's balance and residual filter, and Com);
``generated/`` the codec cantools makes from ``dbc/truck.dbc``, the calibration as one
``const`` struct and Com's tables of the plant's messages, all written by
``python -m ecu_diag.core.generate``; ``binding.py`` loads the host libraries ``make core``
builds, and ``library.py`` gives a C diagnosis system for any calibration, for the ECU's
``--core`` and the tests that hold the C against the Python. See docs/core.md.
"""

# The ECU's diagnosis cores (ecu-diag run|replay|evaluate --core): the Python reference,
# the C core's double build and its float32 build, by the C's numeric type
CORES = ("python", "c", "c-float")
NUMERIC = {"c": "double", "c-float": "float"}
