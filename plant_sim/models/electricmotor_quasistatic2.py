"""electricmotor_quasistatic2 (spec 2.6.2, 3.5, 3.12.3) with the corrected local
controller (3.1)-(3.4) and the power electronics U_em = k_pe U_em_control.

(3.3) is printed as T R/k_a + k_a/R w, which is not a voltage; the dimensionally
right form, the inverse of (2.3), is used: U_temp = T_em_req R_c / k_i,c + k_a,c w
(docs/readings.md). The controller has its own calibration (k_a,c, k_i,c, R_em,c), equal to
the healthy machine: faults change the machine, not the controller's copy.
"""

from __future__ import annotations

import math

import numpy as np

from plant_sim.models.base import Params, dc_current, kernel, record

FAMILY = "electricmotor"


def state(p: Params, w: float = 0.0) -> np.record:
    """U_filt of (2.2)/(3.5), at rest where the machine gives no torque: the back-EMF."""
    return record({"U_filt": float(p["k_a"]) * w})


def parameters(p: Params) -> np.record:
    k_i, k_a, R = float(p["k_i"]), float(p["k_a"]), float(p["R_em"])
    return record({"k_i": k_i, "k_a": k_a, "R_em": R, "k_i_c": k_i, "k_a_c": k_a, "R_em_c": R,
                   "P_max": float(p["P_max"]), "tau_U": float(p["tau_U"]),
                   "I_max": float(p["I_batt_max"]), "U_min": float(p["U_batt_min"]),
                   "w_guard": float(p["w_guard"]), "J": float(p["J_em"]),
                   "k_pe": float(p["k_pe"])})


@kernel
def local_controller(P, T_em_req, w_em_sens, U_batt_sens):
    """U_em_control [V]."""
    U_b = max(U_batt_sens, 0.0)
    w = w_em_sens
    if abs(w) < P.w_guard:              # (3.1)-(3.2) divide by w_em_sens
        upper, lower = U_b, -U_b
    else:
        # (P_max + k_a k_i / R w^2) R / (k_i w)  =  P_max R / (k_i w) + k_a w, with |w|
        # so that the limits keep their order when the shaft turns backwards
        aw = abs(w)
        lim = (P.P_max + P.k_a_c * P.k_i_c / P.R_em_c * aw * aw) * P.R_em_c / (P.k_i_c * aw)
        upper = min(U_b, lim)           # (3.1)
        lower = max(-U_b, -lim)         # (3.2)
    U_temp = T_em_req * P.R_em_c / P.k_i_c + P.k_a_c * w   # (3.3), see above
    if U_temp < lower:                  # (3.4)
        return lower
    if U_temp >= upper:
        return upper
    return U_temp


@kernel
def power_electronics(P, U_em_control):
    """Voltage applied to the machine, U_em [V]."""
    return P.k_pe * U_em_control        # fault f_pe: k_pe != 1 (4.1)


@kernel
def step(P, X, h, U_em, w_em):
    # exact step of 1/(tau_U s + 1) (3.5), U_em held over h
    X.U_filt += (1.0 - math.exp(-h / P.tau_U)) * (U_em - X.U_filt)


@kernel
def voltage(P, X, U_em):
    return X.U_filt


@kernel
def back_emf(P, w):
    """The voltage U [V] at which the machine carries no current at speed w [rad/s]:
    what its terminals show with the DC link open."""
    return P.k_a * w                    # T_em = 0 in (2.3)


@kernel
def no_load_speed(P, U_dc):
    return U_dc / P.k_a                  # T_em = 0 in (2.3)


@kernel
def torque(P, X, U_em, w_em):
    return (X.U_filt * P.k_i - w_em * P.k_a * P.k_i) / P.R_em   # (2.3)


@kernel
def current(P, X, T_em):
    """Machine current I_em [A]."""
    return T_em / P.k_i


@kernel
def battery_current(P, X, I_em, U_em, E_oc, R_batt):
    """I_batt [A], solved with the battery's U_batt = E_oc - R_batt * I_batt."""
    # (2.4) I_batt = I_em |U_filt| / max(0.1, U_batt) with U_batt = E_oc - R_batt I_batt
    I = dc_current(I_em * abs(X.U_filt), E_oc, R_batt, P.U_min)
    lim = P.I_max                       # |I_batt| <= 300 A, torque not limited (3.5)
    return lim if I > lim else (-lim if I < -lim else I)
