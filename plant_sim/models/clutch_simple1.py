"""clutch_simple1 (spec 2.11, 3.7): constant slip torque T_max * ctrl * sign(dw) when
|dw| > 1 rad/s, locked otherwise up to the same capacity; flywheel on the engine side."""

from __future__ import annotations

from plant_sim.models.base import Clutch, Params


class ClutchSimple1(Clutch):
    def __init__(self, p: Params):
        self.T_max = p["T_max"]
        self.J = p["J_clutch"]
        self.slip_speed = p["slip_speed"]

    def slip_torque(self, ctrl: float, dw: float) -> float:
        if dw > 0.0:
            return self.T_max * ctrl          # (2.5)
        if dw < 0.0:
            return -self.T_max * ctrl
        return 0.0

    def capacity(self, ctrl: float) -> float:
        return self.T_max * ctrl


MODEL = ClutchSimple1
