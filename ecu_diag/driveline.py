"""The ECU's wheel-torque balance (4.2) and its residual filter (4.3)-(4.7).

r~ = a w_gb' + b with
  a = (J_gb,tot + m r_w^2 / u_final^2) / u_em,   J_gb,tot = (J_gb + J_em u_em^2 + J_clutch + J_ice) u_gb^2
  b = (T_drag + T_roll + T_brake) / (u_em u_final) + u_gb eta (T_gb,loss - T_ice) / u_em - u_gb eta T_em
valid with a gear selected and the clutch engaged (then a is constant). The derivative
of the noisy w_gb is avoided with the state x = r - alpha a w_gb (4.4):
  x' = -alpha (x + alpha a w_gb) + alpha b,   r = x + alpha a w_gb        (4.5)-(4.6)
(the printed (4.5) lost its minus sign), stepped exactly for inputs held over a tick.
On becoming valid, x = -alpha a w_gb,lp with w_gb low-pass filtered (4.7); the CUSUM
then waits a hold-off.

Input filter (a deviation from the spec, calibration `input_tau_s`; 0 is the spec):
w_gb and b enter (4.5)-(4.6) through F = 1/(tau p + 1). As a is constant while valid,
F(a w_gb' + b) = a (F w_gb)' + F b, so r = alpha/(p + alpha) F r~ is still a residual
of (4.2), now with two poles. Without F, (4.6) passes the speed sensor's white noise
with gain alpha a (200-380 N m here); with F it is cut above 1/tau. With the same
filter as the low-pass of (4.7), the re-initialisation gives r = 0 exactly.
State ranges: x within +-(alpha a w_max + |b|max), b_f within |b|max.
"""

from __future__ import annotations

import math

from ecu_diag.truck_model import filter_gain


class Driveline:
    def __init__(self, model: dict):
        d, e = model["driveline"], model["engine"]
        self.u_em, self.ratios = model["u_em"], model["ratios"]
        self.u_f, self.r_w, self.m0 = d["u_final"], d["r_w"], d["m_init"]
        self.J_side = d["J_gb"] + d["J_em"] * self.u_em ** 2 + d["J_clutch"] + d["J_ice"]
        self._drag = 0.5 * d["rho_air"] * d["C_d"] * d["A_f"] * self.r_w ** 3
        self._roll = d["C_r"] * d["g"] * self.r_w
        self.k_roll, self.w_bf = d["k_roll"], d["w_brake_fade"]
        self.C_r, self.g = d["C_r"], d["g"]
        self.c_mass = self.r_w ** 2 / (self.u_f ** 2 * self.u_em)   # a's part per kg [m^2]
        self.eta, self.T_loss0, self.c_loss, self.w_lf = d["eta"], d["T_loss0"], d["c_loss"], d["w_loss_fade"]
        B, S, N = e["bore"], e["stroke"], e["N_cyl"]
        self.V_d = N * math.pi * S * B * B / 4.0
        self.eta_term = e["eta_term"]
        self._fa = e["k1"] * e["k2"] * e["Pi_max"] * math.sqrt(e["k4"] / B)
        self._fb = e["k1"] * e["k3"] * S * S * e["Pi_max"] * math.sqrt(e["k4"] / B)
        self.p_me0g, self.H, self.w_stop = e["p_me0g"], e["H_l"], e["w_stop"]

    def a(self, gear: int, m: float) -> float:
        u = self.ratios[gear - 1]
        return (self.J_side * u * u + m * self.r_w ** 2 / self.u_f ** 2) / self.u_em

    def T_ice(self, ice_controller: float, w_ice: float) -> float:
        """(3.12.3) engine torque from the fuel command, friction fading at a stop."""
        fade = 1.0 if w_ice >= self.w_stop else max(w_ice, 0.0) / self.w_stop
        p_me0 = self._fa + self._fb * w_ice * w_ice + self.p_me0g
        return (ice_controller * self.eta_term / self.V_d - p_me0 * fade) * self.V_d / (4.0 * math.pi)

    def fuel_rate(self, ice_controller: float, w_ice: float) -> float:
        return ice_controller * max(w_ice, 0.0) / (4.0 * math.pi * self.H)

    def b(self, gear: int, m: float, w_gb: float, w_ice: float, T_ice: float, T_em: float,
          T_brake_control: float) -> float:
        u = self.ratios[gear - 1]
        w_w = w_gb / self.u_f
        T_drag = self._drag * w_w * abs(w_w)
        lim = m * self._roll
        T_roll = max(-lim, min(lim, self.k_roll * w_w))
        T_brake = T_brake_control * max(-1.0, min(1.0, w_w / self.w_bf))
        fade = max(-1.0, min(1.0, w_ice / self.w_lf))
        T_loss = self.T_loss0 * fade + self.c_loss * w_ice
        T_mj = self.u_em * T_em + T_ice
        eta = self.eta if T_mj > T_loss else 1.0 / self.eta
        return ((T_drag + T_roll + T_brake) / (self.u_em * self.u_f)
                + u * eta * (T_loss - T_ice) / self.u_em - u * eta * T_em)


    def road_bound(self, m: float, d_m: float, d_Cr: float, grade: float) -> float:
        """The most a road and a truck off the model put into r~ besides m' w' [N m]: the
        force m' g (C_r' cos theta + sin theta) against the model's m g C_r, with m' within
        m (1 +- d_m), C_r' within C_r (1 +- d_Cr), |sin theta| <= grade and cos theta <= 1:
        m g ((1 + d_m)(C_r (1 + d_Cr) + grade) - C_r) r_w / (u_em u_final); the low-speed
        roll k_roll w_w is clipped at the same force."""
        over = (1.0 + d_m) * (self.C_r * (1.0 + d_Cr) + grade) - self.C_r
        return m * self.g * over * self.r_w / (self.u_em * self.u_f)


class ResidualFilter:
    """(4.3)-(4.7) for one residual with state [x, b_f]: init(a, w_init, b), then
    step(state, a, b, w) -> r, where w is the (input-filtered) speed."""

    def __init__(self, alpha: float, dt: float, input_tau: float):
        self.alpha = alpha
        self.e = math.exp(-alpha * dt)
        self.g = filter_gain(dt, input_tau) if input_tau > 0.0 else 1.0

    def init(self, a: float, w_init: float, b: float) -> list[float]:
        return [-self.alpha * a * w_init, b]         # (4.7), assuming no fault

    def step(self, st: list[float], a: float, b: float, w: float) -> float:
        """r at this tick's sampling instant by (4.6), from the state the ticks before
        left; then the state over the tick by (4.5), with the tick's b held (its commands
        act from this instant on, as U_em_control in U_filt). Returning the state after
        the step put r one tick late against w (alpha a w_gb' dt, 4 N m at 3 rad/s^2)."""
        al = self.alpha
        r = st[0] + al * a * w
        st[1] += self.g * (b - st[1])                # F b
        st[0] = self.e * st[0] + (1.0 - self.e) * (st[1] - al * a * w)
        return r


class Validity:
    """Gear selected and clutch engaged for at least ``delay_s``; then the CUSUM waits
    ``holdoff_s`` (spec 4.5.2-4.5.3). Counters in ticks, range [0, delay + holdoff]."""

    def __init__(self, dt: float, delay_s: float, holdoff_s: float):
        self.delay, self.holdoff = round(delay_s / dt), round(holdoff_s / dt)

    def step(self, ticks_engaged: int, engaged: bool) -> tuple[int, bool, bool, bool]:
        """-> (counter, model valid, just became valid, CUSUM may update)."""
        n = min(ticks_engaged + 1, self.delay + self.holdoff + 1) if engaged else 0
        valid = engaged and n > self.delay
        was_valid = ticks_engaged > self.delay
        return n, valid, valid and not was_valid, valid and n > self.delay + self.holdoff
