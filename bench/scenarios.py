"""Scenarios of the evaluation: the noise of each diagnosis system (spec 4.5)."""

from __future__ import annotations

from plant_sim.scenario import Scenario, build

# Table 4.1 as printed for System 1; the w_gb power 0.05 for Systems 2 and 3 (spec 4.5.2)
SYSTEM_NOISE = {1: {}, 2: {"w_gb": {"additive_power": 0.05}}, 3: {"w_gb": {"additive_power": 0.05}}}


def fault_free(system: int, seed: int, cycle: str = "ftp75") -> Scenario:
    return build(f"calibration system {system}", {"cycle": cycle, "seed": seed,
                                                  "noise": SYSTEM_NOISE[system]})
