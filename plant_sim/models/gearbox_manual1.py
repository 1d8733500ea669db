"""gearbox_manual1 (spec 2.14, 3.9, 3.12.3): 12 ratios, efficiency eta_pos forwards and
1/eta_pos when torque flows back, loss torque constant plus speed-proportional."""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, kernel, record

FAMILY = "gearbox"


def parameters(p: Params) -> np.record:
    return record({"ratios": [float(r) for r in p["ratios"]], "n_gears": len(p["ratios"]),
                   "eta_pos": float(p["eta"]), "eta_neg": 1.0 / p["eta"],
                   "J_gb": float(p["J_gb"]), "T_loss0": float(p["T_loss0"]),
                   "c_loss": float(p["c_loss"]), "w_fade": float(p["w_loss_fade"])})


@kernel
def ratio(P, gear):
    return P.ratios[gear - 1] if gear > 0 else 0.0


@kernel
def inertia(P, gear):
    """Input-referred gearbox inertia [kg m^2]."""
    return P.J_gb


@kernel
def loss_torque(P, gear, w_in):
    # T_gb,loss = f(gear, w): constant plus proportional term (2.14), fading to 0 at rest
    fade = w_in / P.w_fade
    fade = -1.0 if fade < -1.0 else (1.0 if fade > 1.0 else fade)
    return P.T_loss0 * fade + P.c_loss * w_in


@kernel
def output_torque(P, gear, T_in, T_loss):
    eta = P.eta_pos if T_in > T_loss else P.eta_neg     # (3.12.3)
    return (T_in - T_loss) * eta * P.ratios[gear - 1]    # T_gb = (T_mj - T_loss) eta u_gb
