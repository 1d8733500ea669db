"""environment_simple1 (spec 2.4.1): reference speed and slope from the drive cycle,
ambient pressure and temperature."""

from __future__ import annotations

from plant_sim.cycles import Cycle
from plant_sim.models.base import Conditions, Environment, Params


class EnvironmentSimple1(Environment):
    def __init__(self, p: Params, cycle: Cycle):
        self.p_amb = p["p_amb"]
        self.T_amb = p["T_amb"]
        self.rho_air = p["p_amb"] / (p["R_air"] * p["T_amb"])   # ideal gas
        self._t = cycle.time_s.tolist()
        self._v = cycle.speed_mps.tolist()
        self._a = cycle.slope_rad.tolist()
        self._i = 0

    def conditions(self, t_s: float) -> Conditions:
        t, i = self._t, self._i
        if t_s < t[i]:
            i = 0
        while i + 2 < len(t) and t[i + 1] <= t_s:
            i += 1
        if t_s >= t[-1]:
            v, a = self._v[-1], self._a[-1]
        else:
            f = (t_s - t[i]) / (t[i + 1] - t[i])
            v = self._v[i] + f * (self._v[i + 1] - self._v[i])
            a = self._a[i] + f * (self._a[i + 1] - self._a[i])
        self._i = i
        return Conditions(max(0.0, v), a, self.p_amb, self.T_amb, self.rho_air)


MODEL = EnvironmentSimple1
