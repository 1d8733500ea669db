"""mechanicaljoin_gear1 (spec 2.12, 3.8): joins EM and clutch shafts through u_em."""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, kernel, record

FAMILY = "mechanicaljoin"


def parameters(p: Params) -> np.record:
    return record({"u_em": float(p["u_em"])})


@kernel
def torque(P, T_em, T_clutch):
    return T_em * P.u_em + T_clutch      # T_mj = T_em u_em + T_clutch (3.12.3)


@kernel
def w_em(P, w_mj):
    return P.u_em * w_mj                 # w_out = w_em / u_em (2.12)
