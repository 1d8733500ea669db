"""The test bench: plant and ECU in one process over python-can's virtual bus, for
calibration and evaluation runs. This is the only package that imports both
``plant_sim`` and ``ecu_diag``; the ECU itself never imports the plant."""
