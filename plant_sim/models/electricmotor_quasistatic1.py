"""electricmotor_quasistatic1 (spec 2.6.1): a quasi-static DC machine with one
constant k, the torque constant [N m/A] and the speed constant [V s/rad] at once:
T = k I, U = k w + R I, so T = k/R U - k^2/R w (2.1). No filter, no state.

The spec's implemented expressions are used: U_em = U_em,control,
T = k/R U - k^2/R w sign(U) and I_batt = T/k |U| / U_batt. The spec says they differ
from (2.1) only when U or T is negative, so sign(U) is read as +1 for U >= 0 (U = 0 is
the short circuit of (2.1)) and -1 for U < 0. The |U| in I_batt is kept as
implemented although it is not physical for U < 0 (the spec's remark in 2.6.2).
k = L_m I_em in the spec describes a field of constant excitation: k is a constant.

The local controller returns the voltage that gives the requested torque at the
measured speed under these implemented expressions: the U >= 0 branch (the inverse of
(2.1)) when it exists, else the U < 0 branch. With the shaft turning backwards and
|T_req| < k^2 |w| / R neither branch exists (sign(U) leaves a gap); then U = 0, the
short circuit. The result is limited to +-U_batt,sens. The spec gives this model no
power limit (the truck's (3.1)-(3.2) belong to electricmotor_quasistatic2).

I_batt is solved with the source's terminal voltage U_batt = E_oc - R_batt I_batt
(``base.dc_current``), U_batt floored at ``U_batt_min`` as (2.4)'s max{0.1, U_batt}.
"""

from __future__ import annotations


import numpy as np

from plant_sim.models.base import NO_STATE, Params, dc_current, kernel, record

FAMILY = "electricmotor"


def parameters(p: Params) -> np.record:
    k, R = float(p["k"]), float(p["R_em"])
    if k <= 0.0 or R <= 0.0:
        raise ValueError(f"electricmotor_quasistatic1: k and R_em must be > 0, got {k}, {R}")
    return record({"k": k, "R_em": R, "k_pe": float(p["k_pe"]), "J": float(p["J_em"]),
                   "U_min": float(p["U_batt_min"])})


def state(p: Params, w: float = 0.0) -> np.record:
    """No continuous state (at any initial speed w [rad/s])."""
    return record(dict(NO_STATE))


@kernel
def sign_u(U):
    """sign(U) of 2.6.1, +1 at U = 0 where (2.1) holds."""
    return 1.0 if U >= 0.0 else -1.0


@kernel
def local_controller(P, T_em_req, w_em_sens, U_batt_sens):
    """U_em,control [V]: the voltage that gives T_em_req at w_em_sens."""
    U_b = max(U_batt_sens, 0.0)
    a = T_em_req * P.R_em / P.k
    U = a + P.k * w_em_sens              # (2.1) solved for U, the U >= 0 branch
    if U < 0.0:
        U = a - P.k * w_em_sens          # the implemented sign(U) branch, U < 0
        if U >= 0.0:
            U = 0.0                      # no voltage gives T_em_req: short circuit
    return U_b if U > U_b else (-U_b if U < -U_b else U)


@kernel
def power_electronics(P, U_em_control):
    """Voltage applied to the machine, U_em [V]."""
    return P.k_pe * U_em_control         # U_em = k_pe U_em,control, k_pe = 1 healthy


@kernel
def voltage(P, X, U_em):
    return U_em                          # U_em = U_em,control: no filter (2.6.1)


@kernel
def torque(P, X, U_em, w_em):
    return P.k / P.R_em * U_em - P.k * P.k / P.R_em * w_em * sign_u(U_em)   # 2.6.1


@kernel
def current(P, X, T_em):
    """Machine current I_em [A]."""
    return T_em / P.k                    # T_em = k I_em (2.1)


@kernel
def battery_current(P, X, I_em, U_em, E_oc, R_batt):
    """I_batt [A] = I_em |U_em| / U_batt (2.6.1), with U_batt = E_oc - R_batt I_batt."""
    return dc_current(I_em * abs(U_em), E_oc, R_batt, P.U_min)


@kernel
def back_emf(P, w):
    """The voltage U [V] at which the machine carries no current at speed w [rad/s]:
    what its terminals show with the DC link open."""
    return P.k * w                      # T = 0 in (2.1)


@kernel
def no_load_speed(P, U_dc):
    """Speed [rad/s] at which the torque vanishes with U_dc applied forwards."""
    return U_dc / P.k                    # T = 0 in (2.1): w = U / k


@kernel
def step(P, X, h, U_em, w_em):
    """No continuous state."""
    return
