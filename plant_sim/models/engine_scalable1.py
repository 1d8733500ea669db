"""engine_scalable1 (spec 2.10.3, 3.6, 3.12.3): Willans model with the ETH friction
model, the idle controller of 3.6, and an overrun fuel cut-off.

Additions to the spec, documented in the parameter file: outside the idle band the
fuel is cut when the request is below ``T_cutoff`` (so the engine burns nothing while
the EM alone propels and is dragged with its friction; inside the band it is always
fuelled, as the spec's equations); T_idle tapers to zero at w_idle with the gain
``K_idle``; friction fades to zero below ``w_stop`` so a stopped engine does not turn
backwards.
"""

from __future__ import annotations

import bisect
import math

from plant_sim.models.base import Engine, Params

RPM = math.pi / 30.0


class EngineScalable1(Engine):
    def __init__(self, p: Params):
        self.N, self.S, self.B = p["N_cyl"], p["stroke"], p["bore"]
        self.displacement = self.N * math.pi * self.S * self.B ** 2 / 4.0   # V_d
        self.eta = p["eta_term"]
        self.J = p["J_ice"]
        self.H = p["H_l"]
        self.rho_fuel = p["rho_fuel"]
        self.p_me0g = p["p_me0g"]
        # ETH friction: p_me0f = k1 (k2 + k3 S^2 w^2) Pi sqrt(k4/B)   (2.10.3)
        self._fa = p["k1"] * p["k2"] * p["Pi_max"] * math.sqrt(p["k4"] / self.B)
        self._fb = p["k1"] * p["k3"] * self.S ** 2 * p["Pi_max"] * math.sqrt(p["k4"] / self.B)
        self.w_idle, self.w_idle_band = p["w_idle"], p["w_idle"] + p["w_idle_offset"]
        self.K_idle = p["K_idle"]
        self.T_cutoff = p["T_cutoff"]
        self.w_stop = p["w_stop"]
        self._fl_w = [n * RPM for n in p["full_load_speed"]]
        self._fl_T = list(p["full_load_torque"])
        self._k_T = self.displacement / (4.0 * math.pi)   # T = p_me V_d / (4 pi)
        # 3.6: T_idle is the torque that runs the engine at 50 rad/s with no load: its losses
        self.T_idle = self.p_me0(self.w_idle) * self._k_T

    def p_me0(self, w: float) -> float:
        """Friction plus gas-exchange mean effective pressure [Pa]."""
        return self._fa + self._fb * w * w + self.p_me0g

    def full_load_torque(self, w_ice: float) -> float:
        w, T = self._fl_w, self._fl_T
        if w_ice <= w[0]:
            return T[0]
        if w_ice >= w[-1]:
            return T[-1]
        i = bisect.bisect_right(w, w_ice) - 1
        return T[i] + (T[i + 1] - T[i]) * (w_ice - w[i]) / (w[i + 1] - w[i])

    def local_controller(self, T_ice_req: float, w_ice_sens: float) -> float:
        w = max(w_ice_sens, 0.0)
        T = T_ice_req
        if w < self.w_idle_band:
            # idle controller (3.6): T_ice,req = max{T_ice,req,controller, T_idle}, with T_idle
            # tapered near w_idle by a proportional term (the spec's suggested improvement)
            # so the engine settles at w_idle instead of at the band edge
            T = max(T, min(self.T_idle, self.K_idle * (self.w_idle - w)))
        elif T < self.T_cutoff:
            return 0.0                                 # overrun fuel cut-off
        T = min(T, self.full_load_torque(w))
        # ice_controller = p_mf V_d = (p_me + p_me0f + p_me0g) V_d / eta   (3.12.3)
        return max(0.0, (T / self._k_T + self.p_me0(w)) * self.displacement / self.eta)

    def _fade(self, w_ice: float) -> float:
        return 1.0 if w_ice >= self.w_stop else max(w_ice, 0.0) / self.w_stop

    def torque(self, ice_controller: float, w_ice: float) -> float:
        # T_ice = (ice_controller eta / V_d - p_me0f - p_me0g) V_d / (4 pi)   (3.12.3)
        return (ice_controller * self.eta / self.displacement
                - self.p_me0(w_ice) * self._fade(w_ice)) * self._k_T

    def fuel_rate(self, ice_controller: float, w_ice: float) -> float:
        return ice_controller * max(w_ice, 0.0) / (4.0 * math.pi * self.H)   # (3.12.3)

    def loss_power(self, ice_controller: float, w_ice: float) -> float:
        w = max(w_ice, 0.0)
        fuel_power = ice_controller * w / (4.0 * math.pi)
        return (1.0 - self.eta) * fuel_power + self.p_me0(w_ice) * self._fade(w_ice) * self._k_T * w


MODEL = EngineScalable1
