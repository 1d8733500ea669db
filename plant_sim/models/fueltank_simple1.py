"""fueltank_simple1 (spec 2.9): integrates the fuel mass flow."""

from __future__ import annotations

from plant_sim.models.base import FuelTank, Params


class FuelTankSimple1(FuelTank):
    def __init__(self, p: Params):
        self.m_fuel_init = p["m_fuel_init"]

    def d_mass(self, fuel_rate: float) -> float:
        return -max(0.0, fuel_rate)     # m_fueltank = int -max(0, mdot_f) dt


MODEL = FuelTankSimple1
