"""electricmotor_quasistatic2 (spec 2.6.2, 3.5, 3.12.3) with the corrected local
controller (3.1)-(3.4) and the power electronics U_em = k_pe U_em_control.

(3.3) is printed as T R/k_a + k_a/R w, which is not a voltage; the dimensionally
right form, the inverse of (2.3), is used: U_temp = T_em_req R_c / k_i,c + k_a,c w
(NOTES.md). The controller has its own calibration (k_a,c, k_i,c, R_em,c), equal to
the healthy machine: faults change the machine, not the controller's copy.
"""

from __future__ import annotations

import math

from plant_sim.models.base import ElectricMotor, Params


class ElectricMotorQuasistatic2(ElectricMotor):
    def __init__(self, p: Params):
        self.k_i, self.k_a, self.R_em = p["k_i"], p["k_a"], p["R_em"]
        self.k_i_c, self.k_a_c, self.R_em_c = p["k_i"], p["k_a"], p["R_em"]
        self.P_max = p["P_max"]
        self.tau_U = p["tau_U"]
        self.I_max = p["I_batt_max"]
        self.U_min = p["U_batt_min"]
        self.w_guard = p["w_guard"]
        self.J = p["J_em"]
        self.k_pe = p["k_pe"]

    def local_controller(self, T_em_req: float, w_em_sens: float, U_batt_sens: float) -> float:
        U_b = max(U_batt_sens, 0.0)
        w = w_em_sens
        if abs(w) < self.w_guard:           # (3.1)-(3.2) divide by w_em_sens
            upper, lower = U_b, -U_b
        else:
            # (P_max + k_a k_i / R w^2) R / (k_i w)  =  P_max R / (k_i w) + k_a w, with |w|
            # so that the limits keep their order when the shaft turns backwards
            aw = abs(w)
            lim = (self.P_max + self.k_a_c * self.k_i_c / self.R_em_c * aw * aw) \
                * self.R_em_c / (self.k_i_c * aw)
            upper = min(U_b, lim)           # (3.1)
            lower = max(-U_b, -lim)         # (3.2)
        U_temp = T_em_req * self.R_em_c / self.k_i_c + self.k_a_c * w   # (3.3), see above
        if U_temp < lower:                  # (3.4)
            return lower
        if U_temp >= upper:
            return upper
        return U_temp

    def power_electronics(self, U_em_control: float) -> float:
        return self.k_pe * U_em_control     # fault f_pe: k_pe != 1 (4.1)

    def torque(self, U_filt: float, w_em: float) -> float:
        return (U_filt * self.k_i - w_em * self.k_a * self.k_i) / self.R_em   # (2.3)

    def current(self, T_em: float) -> float:
        return T_em / self.k_i

    def battery_current(self, I_em: float, U_filt: float, E_oc: float, R_batt: float) -> float:
        # (2.4) I_batt = I_em |U_filt| / max(0.1, U_batt) with U_batt = E_oc - R_batt I_batt:
        # R I^2 - E I + P = 0, P = I_em |U_filt|; the root near P / E is the physical one.
        P = I_em * abs(U_filt)
        if E_oc <= self.U_min:
            I = P / self.U_min
        else:
            disc = E_oc * E_oc - 4.0 * R_batt * P
            I = E_oc / (2.0 * R_batt) if disc < 0.0 else 2.0 * P / (E_oc + math.sqrt(disc))
            if E_oc - R_batt * I < self.U_min:
                I = P / self.U_min
        lim = self.I_max                    # |I_batt| <= 300 A, torque not limited (3.5)
        return lim if I > lim else (-lim if I < -lim else I)


MODEL = ElectricMotorQuasistatic2
