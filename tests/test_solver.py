"""Halving the integration step changes fuel use and final SoC by less than 0.5 %."""

from __future__ import annotations

import pytest

from conftest import run
from plant_sim.params import load_parameter_file, values


@pytest.mark.slow
def test_halving_the_step_changes_fuel_and_final_soc_below_half_a_percent(ftp75_run):
    n = values(load_parameter_file())["solver"]["substeps"]
    fine = run({"cycle": "ftp75", "seed": 1, "vehicle": {"solver": {"substeps": 2 * n}}})
    fuel, fuel_fine = ftp75_run["fuel_used"][-1], fine["fuel_used"][-1]
    soc, soc_fine = ftp75_run["SoC"][-1], fine["SoC"][-1]
    assert abs(fuel_fine - fuel) / fuel < 0.005
    assert abs(soc_fine - soc) / soc < 0.005
