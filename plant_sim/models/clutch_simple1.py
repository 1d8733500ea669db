"""clutch_simple1 (spec 2.11, 3.7): constant slip torque T_max * ctrl * sign(dw) when
|dw| > 1 rad/s, locked otherwise up to the same capacity; flywheel on the engine side."""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, kernel, record

FAMILY = "clutch"


def parameters(p: Params) -> np.record:
    return record({"T_max": float(p["T_max"]), "J": float(p["J_clutch"]),
                   "slip_speed": float(p["slip_speed"])})


@kernel
def slip_torque(P, ctrl, dw):
    """Torque transmitted while slipping with speed difference dw = w_in - w_out."""
    if dw > 0.0:
        return P.T_max * ctrl          # (2.5)
    if dw < 0.0:
        return -P.T_max * ctrl
    return 0.0


@kernel
def capacity(P, ctrl):
    """Largest torque the clutch transmits without slipping [N m]."""
    return P.T_max * ctrl
