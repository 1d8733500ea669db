"""environment_simple1 (spec 2.4.1): reference speed and slope from the drive cycle,
ambient pressure and temperature."""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, kernel, record

FAMILY = "environment"


def parameters(p: Params) -> np.record:
    return record({"p_amb": float(p["p_amb"]), "T_amb": float(p["T_amb"]),
                   "rho_air": p["p_amb"] / (p["R_air"] * p["T_amb"])})   # ideal gas


def state(p: Params) -> np.record:
    return record({"i": 0})          # the cycle segment of the last call


@kernel
def conditions(P, S, time_s, speed_mps, slope_rad, t_s):
    """(v_ref [m/s], slope [rad], p_amb [Pa], T_amb [K], rho_air [kg/m^3]) at t_s on the
    cycle (time_s, speed_mps, slope_rad), linearly interpolated."""
    t, i = time_s, S.i
    if t_s < t[i]:
        i = 0
    while i + 2 < len(t) and t[i + 1] <= t_s:
        i += 1
    if t_s >= t[-1]:
        v, a = speed_mps[-1], slope_rad[-1]
    else:
        f = (t_s - t[i]) / (t[i + 1] - t[i])
        v = speed_mps[i] + f * (speed_mps[i + 1] - speed_mps[i])
        a = slope_rad[i] + f * (slope_rad[i + 1] - slope_rad[i])
    S.i = i
    return max(0.0, v), a, P.p_amb, P.T_amb, P.rho_air
