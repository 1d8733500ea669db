"""gearbox_manual1 (spec 2.14, 3.9, 3.12.3): 12 ratios, efficiency eta_pos forwards and
1/eta_pos when torque flows back, loss torque constant plus speed-proportional."""

from __future__ import annotations

from plant_sim.models.base import Gearbox, Params


class GearboxManual1(Gearbox):
    def __init__(self, p: Params):
        self.ratios = list(p["ratios"])
        self.n_gears = len(self.ratios)
        self.eta_pos = p["eta"]
        self.eta_neg = 1.0 / p["eta"]
        self.J_gb = p["J_gb"]
        self.T_loss0, self.c_loss = p["T_loss0"], p["c_loss"]
        self.w_fade = p["w_loss_fade"]

    def ratio(self, gear: int) -> float:
        return self.ratios[gear - 1] if gear > 0 else 0.0

    def inertia(self, gear: int) -> float:
        return self.J_gb

    def loss_torque(self, gear: int, w_in: float) -> float:
        # T_gb,loss = f(gear, w): constant plus proportional term (2.14), fading to 0 at rest
        fade = w_in / self.w_fade
        fade = -1.0 if fade < -1.0 else (1.0 if fade > 1.0 else fade)
        return self.T_loss0 * fade + self.c_loss * w_in

    def output_torque(self, gear: int, T_in: float, T_loss: float) -> float:
        eta = self.eta_pos if T_in > T_loss else self.eta_neg     # (3.12.3)
        return (T_in - T_loss) * eta * self.ratios[gear - 1]       # T_gb = (T_mj - T_loss) eta u_gb


MODEL = GearboxManual1
