"""chassis_simple4 (spec 2.15.3, 3.10, 3.12.3): drag, rolling resistance with the
low-speed law T_roll = 1000 w_w, slope, friction brakes; vehicle inertia m r_w^2.

The spec writes T_slope = m g sin(alpha), a force; as a torque it is m g sin(alpha) r_w.
The brake torque fades to zero below ``w_brake_fade`` (the spec's remark that nothing
holds a slightly reversing vehicle at rest)."""

from __future__ import annotations

import math

from plant_sim.models.base import Chassis, Params


class ChassisSimple4(Chassis):
    def __init__(self, p: Params):
        self.m_init = p["m_init"]
        self.r_w = p["r_w"]
        self.u_final = p["u_final"]
        self.g = p["g"]
        self.k_roll = p["k_roll"]
        self._drag = 0.5 * p["C_d"] * p["A_f"] * self.r_w ** 3
        self._roll = p["C_r"] * self.g * self.r_w
        self.w_fade = p["w_brake_fade"]

    def resistance(self, w_w: float, m: float, slope: float, rho_air: float
                   ) -> tuple[float, float, float]:
        T_drag = rho_air * self._drag * w_w * abs(w_w)          # 1/2 rho C_d A w^2 r^3
        lim = m * self._roll                                    # m g C_r r_w
        T_roll = self.k_roll * w_w
        T_roll = lim if T_roll > lim else (-lim if T_roll < -lim else T_roll)
        T_slope = m * self.g * math.sin(slope) * self.r_w
        return T_drag, T_roll, T_slope

    def brake_torque(self, T_brake_control: float, w_w: float) -> float:
        f = w_w / self.w_fade
        f = -1.0 if f < -1.0 else (1.0 if f > 1.0 else f)
        return T_brake_control * f


MODEL = ChassisSimple4
