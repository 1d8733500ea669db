"""fueltank_simple1 (spec 2.9): integrates the fuel mass flow."""

from __future__ import annotations

import numpy as np

from plant_sim.models.base import Params, kernel, record

FAMILY = "fueltank"


def parameters(p: Params) -> np.record:
    return record({"m_fuel_init": float(p["m_fuel_init"])})


@kernel
def d_mass(P, fuel_rate):
    """Rate of change of the fuel in the tank [kg/s]."""
    return -max(0.0, fuel_rate)     # m_fueltank = int -max(0, mdot_f) dt
