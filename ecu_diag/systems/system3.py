"""Diagnosis system 3 (spec 4.4.3, 4.5.3): sensors w_gb, U_batt_a, U_batt_b.

T1  r = U_batt_sens_a - U_batt_sens_b                          (f_U_batt_sens_a, _b)
T2  r = U_batt - U_batt_sens_b, U_batt = n U_oc(SoC) - n R_i I_batt with I_batt =
    I_em |U_filt| / U_batt_sens_b, I_em = (U_filt - w_em k_a) / R_em, U_filt the 0.1 s
    filter of U_em_control, w_em = u_em u_gb w_gb_sens         (f_em_R, f_pe, f_batt_sc, f_w_gb_sens, _b)
T3  (4.2) with T_em from (2.3), T_ice from the fuel command at w_ice = u_gb w_gb
                                                               (f_em_ki, f_em_R, f_pe, f_w_gb_sens)
T4  (4.2) with T_em = k_i I_em, I_em the four roots of (4.8) from I_batt U_batt,
    I_batt = (U_oc - U_batt / n) / R_i, U_batt = U_batt_sens_a; each root's residual
    filtered by (4.3)-(4.6), the smallest real one chosen. Beyond the spec: T4 is not
    valid while a discriminant h^2 +- P is within 3 sigma of its noise of zero (the
    current there is set by the noise: dI_em/dP is unbounded at the double root, where
    the EM works with k_pe halved); its filters restart by (4.7) when it is valid again
                                                               (f_em_ki, f_em_R, f_batt_sc, f_w_gb_sens, _a)
T5  (4.2) with T_em = k_i I_batt U_batt / |U_filt|, I_batt = (n U_oc - U_batt)/(n R_i),
    U_batt = U_batt_sens_b; not valid when |U_filt| < 1 V      (f_em_ki, f_pe, f_batt_sc, f_w_gb_sens, _b)
T6  (4.2) with the shaft speed from the EM, w_em = (U_filt - I_em R_em) / k_a, I_em as
    in T5, w_gb = w_em / (u_em u_gb), and its derivative through the same transformation
    (w_em low-passed every tick, like w_gb, for (4.7)); not valid when |U_filt| < 1 V
                                                               (f_em_ki, f_em_R, f_pe, f_batt_sc, _b)
T7  an extra test (not in Table 4.7; `enabled` in the calibration): T6 with I_batt from the battery
    controller's SoC_est, I_batt = -C_batt dSoC_est/dt through a filtered derivative, and
    U_batt = n U_oc(SoC) - n R_i I_batt from the model: no voltage sensor. It is MSO 45 of
    `ecu-diag structure --system 3`, sensitive to f_em_ki and not to f_w_gb_sens, which
    T3-T5 cannot separate; not valid when |U_filt| < 1 V   (f_em_ki, f_em_R, f_pe, f_batt_sc)
T2-T7 are valid with a gear selected and the clutch engaged from 3 s after
engagement; the dynamic T3-T7 are re-initialised by (4.7) and their CUSUM waits 10 s
more; their speed and b enter through the input filter of ecu_diag.driveline.
SoC is the bus's SoC_est (the previous-sample I_batt of the spec is not needed).
State: one filter [V], residual states [x, b_f] (T4: four) [N m], counters, speed
filters [rad/s], fuel [kg], the SoC_est low-pass of T7's derivative [-], whether (4.8)
was posed the tick before.
"""

from __future__ import annotations

import math

from ecu_diag.systems.base import DiagnosisSystem
from ecu_diag.truck_model import em_torque_bound, filter_gain, interp, power_balance_bound


class System3(DiagnosisSystem):
    number = 3
    dynamic = ("T3", "T4", "T5", "T6", "T7")
    effects = frozenset({("T2", "f_U_batt_sens_b")})
    _common = ("w_gb", "gear", "clutch", "U_em_control", "ice_controller", "T_brake_control",
               "SoC_est")
    reads = {
        "T1": ("U_batt_a", "U_batt_b"),
        "T2": ("w_gb", "gear", "clutch", "U_em_control", "U_batt_b", "SoC_est"),
        "T3": _common,
        "T4": _common + ("U_batt_a",),
        "T5": _common + ("U_batt_b",),
        "T6": _common + ("U_batt_b",),
        "T7": _common,
    }

    def __init__(self, calibration, signal_message, dt):
        super().__init__(calibration, signal_message, dt)
        self.t7 = "T7" in self.test_names
        self.C_batt = calibration["model"]["C_batt"] * 3600.0          # [A s]
        sc = calibration["system3"]
        self.tau_soc = sc["soc_derivative_tau_s"]
        self.a_soc = filter_gain(dt, self.tau_soc)
        self.disc_noise = sc["root_disc_sigmas"] * sc["U_batt_sens_sigma"] / (self.R_i * self.R)
        # T6's speed from the EM off the truck's: c1 w + c2 I_em at most (bounds) [-], [rad/(s A)]
        self.c1 = self.d_ka / (1.0 - self.d_ka)
        self.c2 = (self.R / self.k_a) * ((1.0 + self.d_R) / (1.0 - self.d_Ri) - 1.0) / (1.0 - self.d_ka)

    def init_residual_state(self) -> dict:
        return {"Uf": None, "x3": [0.0, 0.0], "x4": [[0.0, 0.0] for _ in range(4)],
                "x5": [0.0, 0.0], "x6": [0.0, 0.0], "x7": [0.0, 0.0],
                "we6_in": 0.0, "we6_lp": None, "we7_in": 0.0, "we7_lp": None,
                "soc_lp": None, "engaged": 0, "posed": False,
                "w_lp": None, "w_in": None, "fuel": 0.0, "model": None, "dyn": None,
                "x_mass": [0.0, 0.0], "B3": [0.0, 0.0], "B5": [0.0, 0.0], "B7": [0.0, 0.0],
                "i5_in": 0.0, "i5_lp": None, "x6w": [0.0, 0.0], "x6i": [0.0, 0.0]}

    def residuals(self, s, x, usable):
        Uf = self.voltage_filter(s, "Uf", x["U_em_control"])
        if s["soc_lp"] is None:
            s["soc_lp"] = x["SoC_est"]
        s["soc_lp"] += self.a_soc * (x["SoC_est"] - s["soc_lp"])
        self.speed_filters(s, x["w_gb"])
        gear = self.sampled_gear(s, x)
        in_gear = 1 <= gear <= len(self.ratios)
        u_gb = self.ratios[gear - 1] if in_gear else 0.0
        w_gb = x["w_gb"]
        w_em = self.u_em * u_gb * w_gb
        U_oc = interp(x["SoC_est"], self.soc_tab, self.uoc_tab)
        Ua, Ub = x["U_batt_a"], x["U_batt_b"]
        k_i, k_a, R = self.k_i, self.k_a, self.R
        engaged = in_gear and x["clutch"] >= 0.5 and self.dynamic_usable(usable)
        s["engaged"], model_ok, start, update = self.validity.step(s["engaged"], engaged)
        # T4: (4.8) is posed when no discriminant h^2 +- P is within its noise of zero;
        # while it is not, T4 is not valid and its filters restart by (4.7) when it is
        P = ((U_oc - Ua / self.n) / self.R_i) * Ua / R
        h = w_em * k_a / (2.0 * R)
        # the discriminant's noise: sigma_U |dP/dU_batt|, P = (U_oc - U/n) U / (R_i R_em)
        disc_min = self.disc_noise * abs(U_oc - 2.0 * Ua / self.n)
        ok4 = model_ok and abs(h * h + P) >= disc_min and abs(h * h - P) >= disc_min
        start4, s["posed"] = ok4 and not s["posed"], ok4
        uf_ok = abs(Uf) >= self.U_filt_min

        # the EM shaft speeds of T6 and T7 from the EM's voltage equation, filtered every
        # tick like w_gb, so that (4.7) starts from a filtered speed and r = 0
        Uf_div = abs(Uf) if uf_ok else 1.0
        I_b = (self.n * U_oc - Ub) / (self.n * self.R_i)            # from U_batt_sens_b
        I_em5 = I_b * Ub / Uf_div
        we6 = (Uf - I_em5 * R) / k_a
        self.speed_filters(s, we6, "we6_in", "we6_lp")
        if self.robust:                 # I_em of T6, filtered as its speed: for bounds
            self.speed_filters(s, I_em5, "i5_in", "i5_lp")
        if self.t7:
            # dSoC/dt = (SoC - SoC_lp) / tau: the derivative of 1/(tau p + 1), no difference
            I_b7 = -self.C_batt * (x["SoC_est"] - s["soc_lp"]) / self.tau_soc
            U_b7 = max(self.U_min, self.n * U_oc - self.R_pack * I_b7)
            I_em7 = I_b7 * U_b7 / Uf_div
            we7 = (Uf - I_em7 * R) / k_a
            self.speed_filters(s, we7, "we7_in", "we7_lp")

        r1 = Ua - Ub
        I_em2 = (Uf - w_em * k_a) / R
        r2, I_b2 = self._t2(U_oc, I_em2, Uf, Ub)
        s["model"] = (w_em, Uf, I_em2, I_b2, U_oc)   # for bounds and fault_effect
        r3 = r4 = r5 = r6 = r7 = 0.0
        s["dyn"] = None
        if model_ok:
            s["fuel"] += self.dl.fuel_rate(x["ice_controller"], u_gb * w_gb) * self.dt
            m = self.dl.m0 - s["fuel"]
            a = self.dl.a(gear, m)
            to_gb = 1.0 / (self.u_em * u_gb)
            w6 = we6 * to_gb                                        # w_gb from the EM
            w_ice = u_gb * w_gb
            T_ice = self.dl.T_ice(x["ice_controller"], w_ice)
            brake = x["T_brake_control"]

            def b(T_em, wg=w_gb, wi=w_ice, Ti=T_ice):
                return self.dl.b(gear, m, wg, wi, Ti, T_em, brake)
            w_in, w_lp = s["w_in"], s["w_lp"]
            T_em3 = k_i * (Uf - w_em * k_a) / R                        # (2.3)
            b3 = b(T_em3)
            b5 = b(k_i * I_em5)
            T_ice6 = self.dl.T_ice(x["ice_controller"], u_gb * w6)
            b6 = b(k_i * I_em5, w6, u_gb * w6, T_ice6)
            if start:
                s["x3"], s["x5"] = self.rf.init(a, w_lp, b3), self.rf.init(a, w_lp, b5)
                s["x6"] = self.rf.init(a, s["we6_lp"] * to_gb, b6)  # the model's speed
            r3 = self.rf.step(s["x3"], a, b3, w_in)
            if ok4:
                # T4: the four roots of (4.8), each filtered, the smallest real one chosen;
                # while (4.8) stays posed no discriminant changes sign, so the real roots
                # are the ones of the start
                best = None
                for j, (s1, s2) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
                    disc = h * h + s2 * P
                    if disc > 0.0:                  # a complex root is not valid
                        bj = b(k_i * (-h + s1 * math.sqrt(disc)))
                        if start4:
                            s["x4"][j] = self.rf.init(a, w_lp, bj)
                        rj = self.rf.step(s["x4"][j], a, bj, w_in)
                        if best is None or abs(rj) < abs(best):
                            best = rj
                r4 = best
            r5 = self.rf.step(s["x5"], a, b5, w_in)
            r6 = self.rf.step(s["x6"], a, b6, s["we6_in"] * to_gb)
            if self.t7:
                w7 = we7 * to_gb
                b7 = b(k_i * I_em7, w7, u_gb * w7, self.dl.T_ice(x["ice_controller"], u_gb * w7))
                if start:
                    s["x7"] = self.rf.init(a, s["we7_lp"] * to_gb, b7)
                r7 = self.rf.step(s["x7"], a, b7, s["we7_in"] * to_gb)
            # for bounds: the T_em of T3, T5 and T7, T7's battery current and voltage
            s["dyn"] = (start, u_gb, m, T_em3, k_i * I_em5,
                        (I_b7, U_b7) if self.t7 else (0.0, 0.0), Uf_div, a, to_gb)
        return ([r1, r2, r3, r4, r5, r6, r7],
                [True, model_ok, update, update and ok4, update and uf_ok, update and uf_ok,
                 update and uf_ok and self.t7])

    def _t2(self, U_oc: float, I_em: float, Uf: float, Ub: float) -> tuple[float, float]:
        """T2's residual [V] and its battery current [A]: U_batt = n U_oc - n R_i I_batt,
        I_batt = I_em |U_filt| / U_batt_sens_b, within (3.5)'s |I_batt| <= 300 A."""
        I_b = I_em * abs(Uf) / max(self.U_min, Ub)
        I_b = max(-self.I_max, min(self.I_max, I_b))
        return self.n * U_oc - self.n * self.R_i * I_b - Ub, I_b

    def fault_effect(self, test, fault, size, s, x):
        """T2 with ``size`` V more on U_batt_sens_b, less T2 as it is: the offset enters
        both as the voltage compared and in I_batt's division."""
        w_em, Uf, I_em2, I_b2, U_oc = s["model"]
        Ub = x["U_batt_b"]
        return self._t2(U_oc, I_em2, Uf, Ub + size)[0] - self._t2(U_oc, I_em2, Uf, Ub)[0]

    def bounds(self, s, x):
        """T2, U = n U_oc - n R_i I with I = I_em |U_f| / U_b and I_em = (U_f - k_a w)/R:
        with R_em, k_a, R_i within (1 +- d) of the model's, I_em moves by at most
        (|I_em| d_R + k_a |w| d_ka / R)/(1 - d_R), exact, and T2 by n R_i ((1 + d_Ri) |U_f|
        / U_b times that + d_Ri |I|). The dynamic T3-T7: the road and the truck's mass and
        rolling resistance (DiagnosisSystem.road_bound), and T_em off the model's, times
        u_gb / eta through the residual's filter (filtered_bound): T3, (2.3) by
        truck_model.em_torque_bound; T5, k_i I U / |U_f| with I = (n U_oc - U)/(n R_i),
        which R_i off by d_Ri moves by d_Ri/(1 - d_Ri), and k_i by d_ki, exact; T7, the
        power balance by power_balance_bound / |U_f|; T6, T5's, and its speed from the EM,
        w = (U_f - I R_em)/k_a with I = rho I_em5, rho = R_i / R_i': the truck's speed is
        (k_a/k_a') (w + I_em5 (R_em - rho R_em')/k_a), off by c1 w + c2 I_em5 with constant
        |c1| <= d_ka/(1 - d_ka), |c2| <= (R/k_a)((1 + d_R)/(1 - d_Ri) - 1)/(1 - d_ka), which
        a w' turns into c1 filt(a w') + c2 filt(a I_em5'), both from filter states of their
        own (x6w, x6i) like the residual's. T4's roots of (4.8) have no torque bound of their own:
        their rest is calibrated on the design set (docs/robustness.md)."""
        w_em, Uf, I_em2, I_b2, _ = s["model"]
        dI_em = (abs(I_em2) * self.d_R + self.k_a * abs(w_em) * self.d_ka / self.R) / (1.0 - self.d_R)
        dI_b = dI_em * abs(Uf) / max(self.U_min, x["U_batt_b"])
        b2 = self.R_pack * ((1.0 + self.d_Ri) * dI_b + self.d_Ri * abs(I_b2))
        if s["dyn"] is None:
            return [0.0, b2, 0.0, 0.0, 0.0, 0.0, 0.0]
        start, u_gb, m, T_em3, T_em5, (I_b7, U_b7), Uf_div, a, to_gb = s["dyn"]
        road = self.road_bound(s, start, m)
        to_b = u_gb / self.dl.eta
        e3 = em_torque_bound(T_em3, w_em, self.k_i, self.k_a, self.R, self.d_R, self.d_ki, self.d_ka)
        e5 = abs(T_em5) * (self.d_ki + (1.0 + self.d_ki) * self.d_Ri / (1.0 - self.d_Ri))
        e7 = power_balance_bound(I_b7, U_b7, self.k_i, self.R_pack, self.d_ki, self.d_Ri) / Uf_div
        b3 = road + self.filtered_bound(s, "B3", start, to_b * e3)
        b5 = road + self.filtered_bound(s, "B5", start, to_b * e5)
        if start:
            s["x6w"] = self.rf.init(a, s["we6_lp"] * to_gb, 0.0)
            s["x6i"] = self.rf.init(a, s["i5_lp"] * to_gb, 0.0)
        aw = self.rf.step(s["x6w"], a, 0.0, s["we6_in"] * to_gb)      # filt(a w')
        ai = self.rf.step(s["x6i"], a, 0.0, s["i5_in"] * to_gb)       # filt(a I_em5')
        b6 = b5 + self.c1 * abs(aw) + self.c2 * abs(ai)
        b7 = road + self.filtered_bound(s, "B7", start, to_b * e7) if self.t7 else 0.0
        return [0.0, b2, b3, road, b5, b6, b7]
