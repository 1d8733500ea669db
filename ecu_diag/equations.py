"""The spec's equations that the ECU's tests are made of, each written once, as a pure function.

All three diagnosis systems build their residuals from these. The C core's
``src/equations.c`` does the same floating-point operations in the same order, so its
double build gives the same floats. The constants come compiled from the calibration
(``ecu_diag.constants``), reciprocals included. The only divisions left are by data,
and each is guarded where it is used.

| function | spec |
| --- | --- |
| ``em_current``, ``em_torque``, ``em_voltage``, ``em_speed`` | (2.3) T_em = k_i (U_filt - k_a w_em) / R_em |
| ``battery_current_of_em``, ``em_current_of_battery``, ``battery_current`` | (2.4) I_em abs(U_f) / U_batt |
| ``battery_voltage``, ``battery_current_of_voltage`` | (2.4)'s U_batt = n U_oc - n R_i I_batt |
| ``lowpass`` | (3.5): the 1/(tau p + 1) filter, stepped exactly over a tick |
| ``engine_torque``, ``fuel_rate`` | (3.12.3) |
| ``wheel_torque_a``, ``wheel_torque_b`` | (4.2): the wheel-torque balance a w_gb' + b |
| ``road_torque``, ``road_inertia`` | (4.2) with the road measured: the road's force, and a |
| ``residual_filter_init``, ``residual_filter_step`` | (4.7), and (4.3)-(4.6) |
| ``root_discriminant``, ``em_current_root`` | (4.8) |
| ``cusum_step`` | the CUSUM of spec 4.5.1 |
"""

from __future__ import annotations

import math


def _clip(x: float, lo: float, hi: float) -> float:
    return max(lo, min(hi, x))


# -- the electric machine and the battery: (2.3), (2.4) ----------------------------------

def em_current(U_filt: float, w_em: float, k_a: float, inv_R_em: float) -> float:
    """(2.3): I_em = (U_filt - k_a w_em) / R_em [A]."""
    return (U_filt - k_a * w_em) * inv_R_em


def em_torque(U_filt: float, w_em: float, k_i: float, k_a: float, inv_R_em: float) -> float:
    """(2.3): T_em = k_i I_em [N m]."""
    return k_i * em_current(U_filt, w_em, k_a, inv_R_em)


def em_voltage(I_em: float, w_em: float, R_em: float, k_a: float) -> float:
    """(2.3) solved for the voltage: U_filt = R_em I_em + k_a w_em [V]."""
    return R_em * I_em + k_a * w_em


def em_speed(U_filt: float, I_em: float, R_em: float, inv_k_a: float) -> float:
    """(2.3) solved for the speed: w_em = (U_filt - R_em I_em) / k_a [rad/s]."""
    return (U_filt - R_em * I_em) * inv_k_a


def battery_current_of_em(I_em: float, U_filt: float, U_batt: float, U_min: float,
                          I_max: float) -> float:
    """(2.4): I_batt = I_em |U_filt| / max(U_min, U_batt), within (3.5)'s |I_batt| <= I_max
    [A]; 0 where that voltage is not above 0 (or is NaN)."""
    U = U_batt if U_batt > U_min else U_min
    I = I_em * abs(U_filt) / U if U > 0.0 else 0.0
    return _clip(I, -I_max, I_max)


def em_current_of_battery(I_batt: float, U_batt: float, U_filt_abs: float) -> float:
    """(2.4) solved for I_em: I_batt U_batt / |U_filt| [A]; 0 where |U_filt| is not above 0."""
    return I_batt * U_batt / U_filt_abs if U_filt_abs > 0.0 else 0.0


def battery_voltage(E_oc: float, R_pack: float, I_batt: float) -> float:
    """U_batt = n U_oc - n R_i I_batt [V], E_oc = n U_oc, R_pack = n R_i."""
    return E_oc - R_pack * I_batt


def battery_current_of_voltage(E_oc: float, U_batt: float, inv_R_pack: float) -> float:
    """The battery's equation solved for the current: I_batt = (E_oc - U_batt) / R_pack [A]."""
    return (E_oc - U_batt) * inv_R_pack


def battery_current(P: float, E_oc: float, R_pack: float, U_min: float, I_max: float) -> float:
    """I_batt with I (E_oc - R_pack I) = P [A]: (2.4) with U_batt from the battery, as
    the power I_em |U_filt| = I_batt U_batt. It takes the root near P / E_oc, or, with no
    real root, the current of the largest power, E_oc / 2 R_pack. The result is clipped to
    |I_batt| <= I_max, as (3.5) does without limiting the torque; 0 below a U_min not
    above 0."""
    if E_oc <= U_min:
        I = P / U_min if U_min > 0.0 else 0.0
    else:
        disc = E_oc * E_oc - 4.0 * R_pack * P
        I = E_oc / (2.0 * R_pack) if disc < 0.0 else 2.0 * P / (E_oc + math.sqrt(disc))
    return _clip(I, -I_max, I_max)


# -- filters: (3.5) ----------------------------------------------------------------------

def filter_gain(dt: float, tau: float) -> float:
    """The exact discretisation of 1/(tau s + 1) for an input held over dt [-]."""
    return 1.0 - math.exp(-dt / tau)


def lowpass(y: float, u: float, gain: float) -> float:
    """One tick of 1/(tau p + 1) with gain = filter_gain(dt, tau): the 0.1 s filter of (3.5)."""
    return y + gain * (u - y)


# -- the engine: (3.12.3) ----------------------------------------------------------------

def engine_torque(dl, ice_controller: float, w_ice: float) -> float:
    """(3.12.3): the engine torque [N m] from the fuel command [J] at w_ice [rad/s]. The
    friction fades out at a stop. dl: a ``Driveline``."""
    fade = 1.0 if w_ice >= dl.w_stop else max(w_ice, 0.0) * dl.inv_w_stop
    p_me0 = dl.fa + dl.fb * w_ice * w_ice + dl.p_me0g
    return ice_controller * dl.k_fuel - p_me0 * fade * dl.k_friction


def fuel_rate(dl, ice_controller: float, w_ice: float) -> float:
    """(3.12.3): the fuel mass flow [kg/s] of the fuel command [J] at w_ice [rad/s]."""
    return ice_controller * max(w_ice, 0.0) * dl.inv_four_pi_H


# -- the wheel-torque balance (4.2) and its residual filter (4.3)-(4.7) --------------------

def wheel_torque_a(dl, u_gb: float, m: float) -> float:
    """a of (4.2) [kg m^2]: (J_gb,tot + m r_w^2 / u_final^2) / u_em, J_gb,tot = J_side u_gb^2."""
    return dl.J_side_em * u_gb * u_gb + dl.c_mass * m


def wheel_torque_b(dl, u_gb: float, m: float, w_gb: float, w_ice: float, T_ice: float,
                   T_em: float, T_brake_control: float) -> float:
    """b of (4.2) [N m]. It sums drag, roll and brake through the final gear, the gearbox
    loss, and the two torques through u_gb. The efficiency is eta, or 1/eta when the
    torque flows back through the gearbox."""
    w_w = w_gb * dl.inv_u_f
    T_drag = dl.drag * w_w * abs(w_w)
    lim = m * dl.roll
    T_roll = _clip(dl.k_roll * w_w, -lim, lim)
    T_brake = T_brake_control * _clip(w_w * dl.inv_w_bf, -1.0, 1.0)
    T_loss = dl.T_loss0 * _clip(w_ice * dl.inv_w_lf, -1.0, 1.0) + dl.c_loss * w_ice
    eta = dl.eta if dl.u_em * T_em + T_ice > T_loss else dl.inv_eta
    return ((T_drag + T_roll + T_brake) * dl.inv_u_em_u_f
            + u_gb * eta * ((T_loss - T_ice) * dl.inv_u_em - T_em))


def road_torque(dl, m: float, s: float) -> float:
    """The road's force m s on the truck as a term of (4.2)'s b [N m]: m s r_w / (u_em
    u_final), s a specific force [m/s^2]: the accelerometer's a_x, which carries the
    truck's own m v' and the grade's m g sin(alpha) together, or g sin(alpha) alone."""
    return m * s * dl.r_w * dl.inv_u_em_u_f


def road_inertia(dl, u_gb: float, m: float, k_pitch: float) -> float:
    """a of (4.2) when b takes the truck's inertia from the accelerometer (road_torque of
    a_x) [kg m^2]: J_gb,tot / u_em, less what the chassis' pitch k_pitch v' puts into
    a_x = v' + g sin(alpha + k_pitch v'): g k_pitch m r_w^2 / (u_final^2 u_em)."""
    return dl.J_side_em * u_gb * u_gb - dl.c_mass * m * dl.g * k_pitch


def residual_filter_init(rf, a: float, w_init: float, b: float) -> tuple[float, float]:
    """(4.7): the state (x, b_f) on becoming valid, x = -alpha a w_init, assuming no fault.
    rf: a ``ResidualFilter``."""
    return -rf.alpha * a * w_init, b


def residual_filter_step(rf, x: float, b_f: float, a: float, b: float, w: float
                         ) -> tuple[float, float, float]:
    """(4.3)-(4.6): (r, x, b_f) for one tick. r at this tick's sampling instant by (4.6),
    from the state the ticks before left. Then the state over the tick by (4.5), with the
    tick's b held and through the input filter F (b_f = F b; w is F w_gb). Its commands act
    from this instant on, as U_em_control does in U_filt. Returning the state after the
    step put r one tick late against w (alpha a w_gb' dt, 4 N m at 3 rad/s^2)."""
    r = x + rf.alpha * a * w
    b_f = lowpass(b_f, b, rf.g)
    x = rf.e * x + (1.0 - rf.e) * (b_f - rf.alpha * a * w)
    return r, x, b_f


def root_discriminant(h: float, P: float, sign: int) -> float:
    """(4.8)'s inner sign: h^2 + sign P, with h = k_a w_em / 2 R_em, P = I_batt U_batt / R_em."""
    return h * h + P if sign > 0 else h * h - P


def em_current_root(h: float, disc: float, sign: int) -> float:
    """(4.8)'s outer sign: I_em = -h + sign sqrt(disc) [A], for disc > 0 (a negative disc
    taken as 0)."""
    root = math.sqrt(0.0 if disc < 0.0 else disc)
    return -h + root if sign > 0 else -h - root


# -- the CUSUM (spec 4.5.1) --------------------------------------------------------------

def cusum_step(T: float, r: float, nu: float) -> float:
    """s = |r| - nu, g += s, T = g - min g, kept as the recursion T = max(0, T + s): one
    state, bounded below by 0. The caller does not update it while its test is invalid."""
    T = T + abs(r) - nu
    return T if T > 0.0 else 0.0
