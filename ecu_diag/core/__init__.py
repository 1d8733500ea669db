"""The ECU's on-board C99 core, mirroring the on-board Python function for function.

``include/`` and ``src/`` hold the hand-written C (the E2E CRC and counter, the CUSUM,
isolation, the truck model, the driveline's balance and residual filter, and Com);
``generated/`` the codec cantools makes from ``dbc/truck.dbc``, the calibration as one
``const`` struct and Com's tables of the plant's messages, all written by
``python -m ecu_diag.core.generate``; ``binding.py`` loads the host libraries ``make core``
builds, for the tests that hold the C against the Python. See docs/core.md.
"""
