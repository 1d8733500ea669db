"""Fuel and battery energy in, component losses, wheel work and kinetic energy out."""

from __future__ import annotations

import pytest

from plant_sim.energy import energy_balance


@pytest.mark.parametrize("name", ["ftp75_run", "eudc_run"])
def test_energy_balance_closes_within_2_percent(name, request):
    r = request.getfixturevalue(name)
    b = energy_balance(r.energy, *r.kinetic_energy)
    assert abs(b["relative_error"]) < 0.02
    assert b["fuel_energy"] > 10 * abs(b["battery_energy_out"])
    assert b["wheel_work"] > 0 and b["engine_loss"] > 0 and b["gearbox_loss"] > 0


def test_fuel_use_ftp75_above_eudc(ftp75_run, eudc_run):
    def l_per_100km(r):
        return r["fuel_used"][-1] / 0.832 / (r["distance"][-1] / 1000) * 100
    assert l_per_100km(ftp75_run) > l_per_100km(eudc_run) > 20
