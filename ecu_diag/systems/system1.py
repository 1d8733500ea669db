"""Diagnosis system 1 (spec 4.4.1, 4.5.1): sensors T_em, w_gb, I_batt, I_em, U_em.

T1  r = U_em_control - U_em_sens                                   (f_pe, f_U_em_sens)
T2  r = T_em_sens - T_em, T_em by (2.3) from U_filt = 1/(0.1 s + 1) U_em_control and
    w_em = u_em u_gb(gear) w_gb_sens; valid with a gear selected   (f_em_ki, f_em_R, f_pe)
T3  r = I_batt - I_batt_sens, I_batt = I_em |U_filt| / U_batt with U_filt = I_em R_em +
    w_em k_a and U_batt = n U_oc(SoC) - n R_i I_batt solved together (the algebraic
    loop of NOTES.md, solved, not broken); SoC from the bus's SoC_est; valid in gear
                                                                   (f_em_R, f_batt_sc)
T4  r = T_em_sens |U_filt| - I_batt_sens U_batt k_i, U_filt = 1/(0.1 s + 1) U_em_sens,
    U_batt = n U_oc(SoC) - n R_i I_batt_sens; not valid when |I_batt_sens| > 290 A
                                                                   (f_em_ki, f_batt_sc, f_U_em_sens)
Robust (calibration `robust = true`): each test's CUSUM also absorbs its residual's bound
under the parameter bounds of model.bounds (``bounds``); T1 has no model parameter.
State: two filter states [V], range +-600 V, and the CUSUM quantities [0, inf).
"""

from __future__ import annotations

from ecu_diag.systems.base import DiagnosisSystem
from ecu_diag.truck_model import (battery_current, battery_current_bound, em_torque_bound, interp,
                                  power_balance_bound)


class System1(DiagnosisSystem):
    number = 1
    reads = {
        "T1": ("U_em_control", "U_em"),
        "T2": ("T_em", "U_em_control", "w_gb", "gear"),
        "T3": ("I_em", "w_gb", "gear", "I_batt", "SoC_est"),
        "T4": ("T_em", "U_em", "I_batt", "SoC_est"),
    }

    def __init__(self, calibration, signal_message, dt):
        super().__init__(calibration, signal_message, dt)
        self.I_valid = calibration["system1"]["I_batt_valid_max"]

    def init_residual_state(self) -> dict:
        return {"Uf_c": None, "Uf_s": None, "model": None}

    def residuals(self, s, x, usable):
        Uf_c = self.voltage_filter(s, "Uf_c", x["U_em_control"])
        Uf_s = self.voltage_filter(s, "Uf_s", x["U_em"])
        gear = self.sampled_gear(s, x)
        in_gear = 1 <= gear <= len(self.ratios)
        w_em = self.u_em * (self.ratios[gear - 1] if in_gear else 0.0) * x["w_gb"]
        E_oc = self.n * interp(x["SoC_est"], self.soc_tab, self.uoc_tab)
        r1 = x["U_em_control"] - x["U_em"]
        T_em2 = (Uf_c * self.k_i - w_em * self.k_a * self.k_i) / self.R
        r2 = x["T_em"] - T_em2
        U_f3 = x["I_em"] * self.R + w_em * self.k_a
        I_b = battery_current(x["I_em"] * abs(U_f3), E_oc, self.R_pack, self.U_min, self.I_max)
        r3 = I_b - x["I_batt"]
        U_b4 = E_oc - self.R_pack * x["I_batt"]
        r4 = x["T_em"] * abs(Uf_s) - x["I_batt"] * U_b4 * self.k_i
        s["model"] = (T_em2, w_em, I_b, E_oc, U_b4)   # for bounds
        return [r1, r2, r3, r4], [True, in_gear, in_gear, abs(x["I_batt"]) <= self.I_valid]

    def bounds(self, s, x):
        """With k_i, k_a, R_em and R_i of the plant within (1 +- d) of the model's:
        T2, T_em = k_i (U - k_a w)/R at the corners: truck_model's em_torque_bound, exact;
        T3, I = P/U, P = I_em |I_em R + k_a w|, U = E - n R_i I: truck_model's
            battery_current_bound, to first order;
        T4, the power balance T U_f = k_i I U, which R_em and k_a do not enter:
            truck_model's power_balance_bound, exact."""
        T_em2, w_em, I_b, E_oc, U_b4 = s["model"]
        b2 = em_torque_bound(T_em2, w_em, self.k_i, self.k_a, self.R, self.d_R, self.d_ki, self.d_ka)
        b3 = battery_current_bound(x["I_em"], w_em, I_b, E_oc, self.R, self.k_a, self.R_pack,
                                   self.d_R, self.d_ka, self.d_Ri, self.U_min)
        b4 = power_balance_bound(x["I_batt"], U_b4, self.k_i, self.R_pack, self.d_ki, self.d_Ri)
        return [0.0, b2, b3, b4]
