"""The ECU's model of the truck's correct behaviour, from its calibration [model].

Small pure functions a fixed-point port maps one to one: lookups with linear
interpolation, guarded divisions and square roots.
"""

from __future__ import annotations

import math


def interp(x: float, xs: list[float], ys: list[float]) -> float:
    """Linear interpolation in a table, clamped at its ends (at most len(xs) steps)."""
    if x <= xs[0]:
        return ys[0]
    for i in range(1, len(xs)):
        if x <= xs[i]:
            return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1])
    return ys[-1]


def filter_gain(dt: float, tau: float) -> float:
    """Exact discretisation of 1/(tau s + 1) for an input held over dt."""
    return 1.0 - math.exp(-dt / tau)


def battery_current(P: float, E_oc: float, R: float, U_min: float, I_max: float) -> float:
    """I_batt with I (E_oc - R I) = P, the root near P / E_oc (2.4 with the battery),
    clipped to |I_batt| <= I_max as (3.5) does without limiting the torque."""
    if E_oc <= U_min:
        I = P / U_min
    else:
        disc = E_oc * E_oc - 4.0 * R * P
        I = E_oc / (2.0 * R) if disc < 0.0 else 2.0 * P / (E_oc + math.sqrt(disc))
    return I_max if I > I_max else (-I_max if I < -I_max else I)


def battery_current_bound(I_em: float, w_em: float, I_b: float, E_oc: float, R: float,
                          k_a: float, R_pack: float, d_R: float, d_ka: float, d_Ri: float,
                          U_min: float) -> float:
    """How far I_batt = P / U, P = I_em |I_em R + k_a w_em|, U = E_oc - R_pack I_batt, can
    be from ``I_b`` with R, k_a and R_pack within (1 +- d) of the model's, to first order:
    (dP + I^2 R_pack d_Ri) / (U - R_pack |I|), dP = |I_em| (|I_em| R d_R + |w_em| k_a d_ka)."""
    dP = abs(I_em) * (abs(I_em) * R * d_R + abs(w_em) * k_a * d_ka)
    U = E_oc - R_pack * I_b - R_pack * abs(I_b)
    return (dP + I_b * I_b * R_pack * d_Ri) / (U if U > U_min else U_min)


def em_torque_bound(T: float, w_em: float, k_i: float, k_a: float, R: float, d_R: float,
                    d_ki: float, d_ka: float) -> float:
    """How far T_em = k_i (U_filt - k_a w_em) / R_em (2.3) can be from the model's ``T``
    with k_i, k_a and R_em within (1 +- d) of the model's: the exact worst case at the
    corners, |T| (d_ki + d_R)/(1 - d_R) + (k_i k_a |w_em| / R) d_ka (1 + d_ki)/(1 - d_R)."""
    return (abs(T) * (d_ki + d_R) + k_i * k_a * abs(w_em) / R * d_ka * (1.0 + d_ki)) / (1.0 - d_R)


def power_balance_bound(I_b: float, U_b: float, k_i: float, R_pack: float, d_ki: float,
                        d_Ri: float) -> float:
    """How far k_i I_batt U_batt, U_batt = E_oc - R_pack I_batt (the power balance of
    T_em |U_filt| = k_i I_em |U_filt| = k_i I_batt U_batt), can be from the model's with
    k_i and R_pack within (1 +- d): exact, k_i (d_ki |I U| + (1 + d_ki) R_pack d_Ri I^2);
    R_em and k_a do not enter it."""
    return k_i * (d_ki * abs(I_b * U_b) + (1.0 + d_ki) * R_pack * d_Ri * I_b * I_b)
