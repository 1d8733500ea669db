"""Diagnosis system 2 (spec 4.4.2, 4.5.2): sensors w_ice, w_gb, I_batt, I_em, U_em.

T1  r = U_em_control - U_em_sens                                      (f_pe, f_U_em_sens)
T2  r = I_batt_sens - I_batt, as System 1's T3                        (f_em_R, f_batt_sc)
T3  the wheel-torque balance (4.2) with T_em from (2.3) on U_filt = 1/(0.1 s + 1)
    U_em_control and w_em = u_em u_gb w_gb_sens, T_ice from the fuel command and
    w_ice_sens; filtered by (4.3)-(4.6), alpha = 0.1                  (f_em_ki, f_em_R, f_pe)
T4  the same balance with T_em = k_i I_em, I_em = I_batt_sens U_batt / |U_filt|,
    U_filt = 1/(0.1 s + 1) U_em_sens, U_batt = n U_oc(SoC) - n R_i I_batt_sens;
    not valid when |U_filt| < 1 V                                     (f_em_ki, f_batt_sc, f_U_em_sens)
T5  an extra test (not in the spec's Table 4.5; `enabled` in the calibration): the EM's
    voltage equation r = U_filt - I_em_sens R_em - k_a w_em, U_filt = 1/(0.1 s + 1)
    U_em_sens, w_em = u_em u_gb w_gb_sens: the 9-relation MSO of `ecu-diag structure
    --system 2` with this signature; valid with a gear selected       (f_em_R, f_U_em_sens)
T3 and T4 are valid with a gear selected and the clutch engaged from 3 s after
engagement, re-initialised by (4.7), and their CUSUM waits 10 s more; w_gb and b
enter them through the input filter of ecu_diag.driveline.
State: filters [V], residual states [x, b_f] [N m], engaged-tick counter, w_gb
filters [rad/s], fuel used [kg] (for the mass), CUSUM quantities.
"""

from __future__ import annotations

from ecu_diag.systems.base import DiagnosisSystem
from ecu_diag.truck_model import (battery_current, battery_current_bound, em_torque_bound, interp,
                                  power_balance_bound)


class System2(DiagnosisSystem):
    number = 2
    dynamic = ("T3", "T4")
    effects = frozenset({("T5", "f_U_em_sens"), ("T5", "f_em_R")})
    reads = {
        "T1": ("U_em_control", "U_em"),
        "T2": ("I_em", "w_gb", "gear", "I_batt", "SoC_est"),
        "T3": ("w_gb", "w_ice", "gear", "clutch", "U_em_control", "ice_controller",
               "T_brake_control"),
        "T4": ("w_gb", "w_ice", "gear", "clutch", "U_em", "I_batt", "SoC_est", "ice_controller",
               "T_brake_control"),
        "T5": ("U_em", "I_em", "w_gb", "gear"),
    }

    def init_residual_state(self) -> dict:
        return {"Uf_c": None, "Uf_s": None, "x3": [0.0, 0.0], "x4": [0.0, 0.0], "engaged": 0,
                "w_lp": None, "w_in": None, "fuel": 0.0, "model": None, "dyn": None,
                "x_mass": [0.0, 0.0], "B3": [0.0, 0.0], "B4": [0.0, 0.0]}

    def residuals(self, s, x, usable):
        Uf_c = self.voltage_filter(s, "Uf_c", x["U_em_control"])
        Uf_s = self.voltage_filter(s, "Uf_s", x["U_em"])
        self.speed_filters(s, x["w_gb"])
        gear = self.sampled_gear(s, x)
        in_gear = 1 <= gear <= len(self.ratios)
        u_gb = self.ratios[gear - 1] if in_gear else 0.0
        w_gb, w_em = x["w_gb"], self.u_em * u_gb * x["w_gb"]
        E_oc = self.n * interp(x["SoC_est"], self.soc_tab, self.uoc_tab)
        s["fuel"] += self.dl.fuel_rate(x["ice_controller"], x["w_ice"]) * self.dt
        m = self.dl.m0 - s["fuel"]

        r1 = x["U_em_control"] - x["U_em"]
        U_f2 = x["I_em"] * self.R + w_em * self.k_a
        I_b2 = battery_current(x["I_em"] * abs(U_f2), E_oc, self.R_pack, self.U_min, self.I_max)
        r2 = x["I_batt"] - I_b2
        r5 = Uf_s - U_f2                 # (2.3) on the sensors: U_filt = R_em I_em + k_a w_em
        s["model"] = (w_em, I_b2, E_oc)  # for bounds

        s["engaged"], model_ok, start, update = self.validity.step(
            s["engaged"], in_gear and x["clutch"] >= 0.5 and self.dynamic_usable(usable))
        r3 = r4 = 0.0
        ok4 = abs(Uf_s) >= self.U_filt_min
        s["dyn"] = None
        if model_ok:
            a = self.dl.a(gear, m)
            T_ice = self.dl.T_ice(x["ice_controller"], x["w_ice"])
            T_em3 = (Uf_c * self.k_i - w_em * self.k_a * self.k_i) / self.R
            b3 = self.dl.b(gear, m, w_gb, x["w_ice"], T_ice, T_em3, x["T_brake_control"])
            U_b = E_oc - self.R_pack * x["I_batt"]
            Uf = abs(Uf_s) if ok4 else 1.0      # 1 V instead of |U_filt| below 1 V
            T_em4 = self.k_i * x["I_batt"] * U_b / Uf
            b4 = self.dl.b(gear, m, w_gb, x["w_ice"], T_ice, T_em4, x["T_brake_control"])
            if start:
                s["x3"], s["x4"] = self.rf.init(a, s["w_lp"], b3), self.rf.init(a, s["w_lp"], b4)
            r3 = self.rf.step(s["x3"], a, b3, s["w_in"])
            r4 = self.rf.step(s["x4"], a, b4, s["w_in"])
            s["dyn"] = (start, u_gb, m, T_em3, U_b, Uf)      # for bounds
        return [r1, r2, r3, r4, r5], [True, in_gear, update, update and ok4, in_gear]

    def fault_effect(self, test, fault, size, s, x):
        """T5 = U_filt - R_em I_em - k_a w_em: an offset of ``size`` V on U_em_sens moves
        U_filt by it (taken whole at once: the 0.1 s filter's lag is left to kappa); R_em
        times ``size`` gives U_filt - k_a w_em = size R_em I_em, so T5 moves by
        (size - 1) R_em I_em_sens."""
        if fault == "f_U_em_sens":
            return size
        if fault == "f_em_R":
            return (size - 1.0) * self.R * x["I_em"]
        raise ValueError(f"no fault effect of {fault} on {test}")

    def bounds(self, s, x):
        """T2 as System 1's T3 (truck_model.battery_current_bound); T5, linear in R_em and
        k_a: |I_em| R d_R + |w_em| k_a d_ka, exact. T3 and T4, the wheel-torque balance:
        the road and the truck's mass and rolling resistance (DiagnosisSystem.road_bound),
        and T_em off the model's, (2.3) by truck_model.em_torque_bound for T3 and the power
        balance by power_balance_bound / |U_filt| for T4, times u_gb / eta through the
        residual's filter (filtered_bound): b carries u_gb eta T_em, eta or 1/eta."""
        w_em, I_b2, E_oc = s["model"]
        b2 = battery_current_bound(x["I_em"], w_em, I_b2, E_oc, self.R, self.k_a, self.R_pack,
                                   self.d_R, self.d_ka, self.d_Ri, self.U_min)
        b5 = abs(x["I_em"]) * self.R * self.d_R + abs(w_em) * self.k_a * self.d_ka
        b3 = b4 = 0.0
        if s["dyn"] is not None:
            start, u_gb, m, T_em3, U_b, Uf = s["dyn"]
            road = self.road_bound(s, start, m)
            to_b = u_gb / self.dl.eta
            e3 = em_torque_bound(T_em3, w_em, self.k_i, self.k_a, self.R, self.d_R, self.d_ki, self.d_ka)
            e4 = power_balance_bound(x["I_batt"], U_b, self.k_i, self.R_pack, self.d_ki, self.d_Ri) / Uf
            b3 = road + self.filtered_bound(s, "B3", start, to_b * e3)
            b4 = road + self.filtered_bound(s, "B4", start, to_b * e4)
        return [0.0, b2, b3, b4, b5]
