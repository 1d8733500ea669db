"""generator_quasistatic1_std (spec 2.7.1): the quasi-static DC machine of
electricmotor_quasistatic1 with the relationships of (2.1), used as a generator on
the shaft of inertia_simple1 (series hybrid, spec 2.1.3).

Sign convention. ``torque`` returns T_gen, the torque that brakes the shaft it sits
on, positive when generating: the shaft sees T_net = T_ice - T_gen (2.8). In the
motor convention of (2.1) the machine's torque is -T_gen, so
T_gen = k/R_em (k w - U) and the machine current I_gen = -T_gen / k, negative when
generating ("the current is by definition negative", 2.7.1). The DC current it gives
the electric split is I_gen U / U_batt, negative too (it charges the battery).

"The current is a forward signal": the generator's current follows from its own torque
and voltage and is passed forward to the electric split; the motor's current is the
reply of the battery to the motor's demand. Here both use the same battery_current.

Only mechanical -> electrical power (2.7): the converter applies no negative voltage
(``voltage`` takes max{U, 0}) and no current flows into the machine (T_gen >= 0, so
I_gen <= 0). Then T_gen > 0 only when k w > U >= 0: the shaft turns forwards, the
mechanical power T_gen w is positive and the electrical power -I_gen U delivered is
positive, their difference the copper loss I_gen^2 R_em. At standstill or backwards
the generator neither brakes nor drives. The sign(U) term of 2.6.1's implemented
expressions never acts (U >= 0).

The local controller takes the requested braking torque (negative requests read as 0)
and returns U = k w - T_req R_em / k, the inverse of (2.1), limited to [0, U_batt,sens]:
at a speed where k w exceeds the DC voltage the machine brakes at least
k/R_em (k w - U_batt) (nothing blocks the current of a DC machine whose back-EMF is
above the DC link), and a request above the short-circuit torque k^2 w / R_em gives U = 0.
"""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import NO_STATE, Params, dc_current, kernel, record

FAMILY = "generator"


def parameters(p: Params) -> np.record:
    k, R = float(p["k"]), float(p["R_em"])
    if k <= 0.0 or R <= 0.0:
        raise ValueError(f"generator_quasistatic1_std: k and R_em must be > 0, got {k}, {R}")
    return record({"k": k, "R_em": R, "k_pe": float(p["k_pe"]), "J": float(p["J_em"]),
                   "U_min": float(p["U_batt_min"])})


def state(p: Params, w: float = 0.0) -> np.record:
    """No continuous state (at any initial speed w [rad/s])."""
    return record(dict(NO_STATE))


@kernel
def local_controller(P, T_gen_req, w_gen_sens, U_batt_sens):
    """U_gen,control [V] for the requested braking torque T_gen_req [N m]."""
    U_b = max(U_batt_sens, 0.0)
    U = P.k * w_gen_sens - max(T_gen_req, 0.0) * P.R_em / P.k   # (2.1) solved for U
    return U_b if U > U_b else (0.0 if U < 0.0 else U)


@kernel
def power_electronics(P, U_control):
    """Voltage applied to the machine [V]."""
    return P.k_pe * U_control            # U = k_pe U_control, k_pe = 1 healthy


@kernel
def voltage(P, X, U):
    return max(U, 0.0)                   # the converter applies no negative voltage


@kernel
def torque(P, X, U, w):
    """T_gen [N m], braking the shaft; >= 0 (mechanical -> electrical only)."""
    T_gen = P.k / P.R_em * (P.k * w - voltage(P, X, U))   # -(2.1): k/R U - k^2/R w
    return max(T_gen, 0.0)


@kernel
def current(P, X, T_gen):
    """Machine current I_gen [A], negative when generating."""
    return -T_gen / P.k                  # motor-convention torque -T_gen = k I (2.1)


@kernel
def battery_current(P, X, I_gen, U, E_oc, R_batt):
    """DC current [A] at the battery's terminal voltage E_oc - R_batt I_batt; < 0 when
    generating."""
    return dc_current(I_gen * voltage(P, X, U), E_oc, R_batt, P.U_min)   # I U / U_batt


@kernel
def back_emf(P, w):
    """The voltage U [V] at which the machine carries no current at speed w [rad/s]:
    what its terminals show with the DC link open."""
    return P.k * w                      # k w = U at zero current (2.1)


@kernel
def no_load_speed(P, U_dc):
    """Speed [rad/s] above which the generator delivers current into U_dc."""
    return U_dc / P.k                    # k w = U at zero current (2.1)


@kernel
def step(P, X, h, U, w):
    """No continuous state."""
    return
