"""mechanicaljoin_gear1 (spec 2.12, 3.8): joins EM and clutch shafts through u_em."""

from __future__ import annotations

from plant_sim.models.base import MechanicalJoin, Params


class MechanicalJoinGear1(MechanicalJoin):
    def __init__(self, p: Params):
        self.u_em = p["u_em"]

    def torque(self, T_em: float, T_clutch: float) -> float:
        return T_em * self.u_em + T_clutch      # T_mj = T_em u_em + T_clutch (3.12.3)

    def w_em(self, w_mj: float) -> float:
        return self.u_em * w_mj                 # w_out = w_em / u_em (2.12)


MODEL = MechanicalJoinGear1
