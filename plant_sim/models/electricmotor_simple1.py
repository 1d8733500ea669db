"""electricmotor_simple1 (spec 2.6.3): a DC machine with armature inductance,
U - R_em I - L dI/dt - k_e dtheta/dt = 0 and T = k_m I. Its one state is the current I.

The spec gives no battery-current expression for this model; the converter is read
as lossless, so the DC side carries the terminal power I U (no |U| as in 2.6.1),
solved with the source's terminal voltage U_batt = E_oc - R_batt I_batt floored at
``U_batt_min`` (as electricmotor_quasistatic1).

The local controller inverts the steady state of the armature equation,
U = T R_em / k_m + k_e w (the L dI/dt term is left to the plant: the controller
ignores the electrical time constant L/R_em), limited to +-U_batt,sens. Before that,
the look-up table of 2.6.3 reduces the requested torque when |T_req| < 0.3 N m; its
figure is missing from the spec, so a table is chosen (parameter file): the factor
rises linearly from 0 at 0 N m to 1 at 0.3 N m, so T = T_req |T_req| / 0.3 N m below
0.3 N m.

``step`` integrates dI/dt = (U - R_em I - k_e w) / L exactly over h with U and w held:
with them held this is a plain first-order lag of time constant L / R_em towards
(U - k_e w) / R_em, and the exact step stays stable for steps near L / R_em.
"""

from __future__ import annotations

import math

import numpy as np

from plant_sim.models.base import Params, dc_current, interpolate, kernel, record

FAMILY = "electricmotor"


def parameters(p: Params) -> np.record:
    R, L, k_m = float(p["R_em"]), float(p["L"]), float(p["k_m"])
    if R <= 0.0 or L <= 0.0 or k_m <= 0.0:
        raise ValueError(f"electricmotor_simple1: R_em, L and k_m must be > 0, got {R}, {L}, {k_m}")
    T_tab = [float(t) for t in p["low_torque_table"]]
    f_tab = [float(f) for f in p["low_torque_factor"]]
    if len(T_tab) != len(f_tab) or len(T_tab) < 2:
        raise ValueError("electricmotor_simple1: low_torque_table and low_torque_factor "
                         "must be of the same length >= 2")
    return record({"R_em": R, "L": L, "k_e": float(p["k_e"]), "k_m": k_m,
                   "k_pe": float(p["k_pe"]), "J": float(p["J_em"]),
                   "U_min": float(p["U_batt_min"]), "tau": L / R,
                   "low_T": T_tab, "low_f": f_tab})


def state(p: Params, w: float = 0.0) -> np.record:
    """The armature current [A] at the start, at rest without torque at any initial speed
    w [rad/s]: I = 0."""
    return record({"I": 0.0})


@kernel
def reduced_torque(P, T_em_req):
    """The request after the low-torque table of 2.6.3 [N m]."""
    return T_em_req * interpolate(abs(T_em_req), P.low_T, P.low_f)


@kernel
def local_controller(P, T_em_req, w_em_sens, U_batt_sens):
    """U_em,control [V]."""
    U_b = max(U_batt_sens, 0.0)
    # steady state of U - R I - k_e w = 0 with I = T / k_m  (2.6.3)
    U = reduced_torque(P, T_em_req) * P.R_em / P.k_m + P.k_e * w_em_sens
    return U_b if U > U_b else (-U_b if U < -U_b else U)


@kernel
def power_electronics(P, U_em_control):
    """Voltage applied to the machine, U_em [V]."""
    return P.k_pe * U_em_control         # U_em = k_pe U_em,control, k_pe = 1 healthy


@kernel
def voltage(P, X, U_em):
    return U_em                          # the applied voltage, no filter


@kernel
def torque(P, X, U_em, w_em):
    return P.k_m * X.I                   # k_m I - T = 0 (2.6.3)


@kernel
def current(P, X, T_em):
    """Machine current I [A] (equal to X.I for T_em = torque(...))."""
    return T_em / P.k_m                  # k_m I - T = 0 (2.6.3)


@kernel
def battery_current(P, X, I_em, U_em, E_oc, R_batt):
    """I_batt [A] carrying the terminal power I_em U_em from U_batt = E_oc - R_batt I_batt."""
    return dc_current(I_em * U_em, E_oc, R_batt, P.U_min)


@kernel
def back_emf(P, w):
    """The voltage U [V] at which the machine carries no current at speed w [rad/s]:
    what its terminals show with the DC link open."""
    return P.k_e * w                    # U - k_e w = 0 at I = 0 (2.6.3)


@kernel
def no_load_speed(P, U_dc):
    """Steady speed [rad/s] at zero current with U_dc applied."""
    return U_dc / P.k_e                  # U - k_e w = 0 at I = 0 (2.6.3)


@kernel
def step(P, X, h, U_em, w_em):
    """Advance the current I over h [s] with U_em and w_em held."""
    # L dI/dt = U - R I - k_e w  (2.6.3): a first-order lag, stepped exactly
    I_ss = (U_em - P.k_e * w_em) / P.R_em
    X.I = I_ss + (X.I - I_ss) * math.exp(-h / P.tau)
