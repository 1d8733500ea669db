"""vehicledriver_simple1 (spec 2.2.1, 3.3, 3.12.1): PI on the speed error, saturated
to [-1, 1] without anti-windup; 12-gear shift table; clutch pressed for a fixed time
at every gear change."""

from __future__ import annotations

from plant_sim.models.base import DriverOutput, Params, VehicleDriver


class VehicleDriverSimple1(VehicleDriver):
    def __init__(self, p: Params, v_ref0: float = 0.0):
        self.K_p, self.K_i = p["K_p"], p["K_i"]
        self.shift_time = p["shift_clutch_time"]
        self.eps = p["eps_speed"]
        self.up = p["upshift_speed"]      # up[g-1]: speed to shift up into gear g
        self.down = p["downshift_speed"]  # down[g-1]: speed to shift down out of gear g
        self.n_gears = len(self.up)
        self.integral = 0.0
        self.gear = 1 if v_ref0 > self.eps else 0   # first gear from the reference speed
        self.shift_timer = 0.0

    def _select_gear(self, v_ref: float, v: float) -> int:
        g = self.gear
        if g == 0:
            return 1 if v_ref > self.eps else 0
        if g == 1 and v_ref <= self.eps and v < self.down[1]:
            return 0
        while g < self.n_gears and v > self.up[g]:     # skip gears the speed is past
            g += 1
        while g >= 2 and v < self.down[g - 1]:
            g -= 1
        return g

    def step(self, dt: float, v_ref: float, v: float) -> DriverOutput:
        e = v_ref - v                                   # (3.12.1)
        self.integral += e * dt                         # no anti-windup (2.2.1)
        pi = self.K_p * e + self.K_i * self.integral
        pi = -1.0 if pi < -1.0 else (1.0 if pi >= 1.0 else pi)
        if self.shift_timer > 0.0:
            self.shift_timer = max(0.0, self.shift_timer - dt)
        else:
            g = self._select_gear(v_ref, v)
            if g != self.gear:
                self.gear = g
                self.shift_timer = self.shift_time
        clutch = 0.0 if self.shift_timer > 0.0 else 1.0
        return DriverOutput(max(pi, 0.0), -min(pi, 0.0), self.gear, clutch)


MODEL = VehicleDriverSimple1
