"""ecu_diag: the diagnostic ECU (frames in, residuals, CUSUM tests, isolation, DTCs out).

Built in the next issues; it knows the truck only through its calibration file and
never imports plant_sim.
"""
