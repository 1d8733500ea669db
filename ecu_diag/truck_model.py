"""The ECU's table lookup and the bounds of what the truck off its model puts into a residual.

Small pure functions a fixed-point port maps one to one. The spec's equations
themselves are in ``ecu_diag.equations``.
"""

from __future__ import annotations


def interp(x: float, xs: list[float], ys: list[float]) -> float:
    """Linear interpolation in a table, clamped at its ends (at most len(xs) steps)."""
    if x <= xs[0]:
        return ys[0]
    for i in range(1, len(xs)):
        if x <= xs[i]:
            return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1])
    return ys[-1]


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


def road_bound(dl, m: float, d_m: float, d_Cr: float, grade: float) -> float:
    """The most a road and a truck off the model put into r~ of (4.2) besides m' w' [N m].
    That is the force m' g (C_r' cos theta + sin theta) against the model's m g C_r, with
    m' within m (1 +- d_m), C_r' within C_r (1 +- d_Cr), |sin theta| <= grade and
    cos theta <= 1: m g ((1 + d_m)(C_r (1 + d_Cr) + grade) - C_r) r_w / (u_em u_final).
    The low-speed roll k_roll w_w is clipped at the same force. dl: a ``Driveline``."""
    over = (1.0 + d_m) * (dl.C_r * (1.0 + d_Cr) + grade) - dl.C_r
    return m * dl.g * over * dl.r_w / dl.u_em_u_f
