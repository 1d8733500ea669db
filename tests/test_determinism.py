"""Same scenario and seed: the same output bit for bit; other seeds: independent noise."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run

BASE = {"cycle": "eudc", "duration_s": 60.0}


def test_same_seed_gives_identical_output():
    a, b = run({**BASE, "seed": 11}), run({**BASE, "seed": 11})
    assert a.data.tobytes() == b.data.tobytes()


def test_different_seeds_give_independent_noise():
    a, b = run({**BASE, "seed": 1}), run({**BASE, "seed": 2})
    na = a["w_gb_sens"] - a["w_gb"]
    nb = b["w_gb_sens"] - b["w_gb"]
    assert abs(np.corrcoef(na, nb)[0, 1]) < 0.05


def test_sensors_have_independent_noise_within_a_run():
    r = run({**BASE, "seed": 5})
    n1 = r["U_batt_a_sens"] - r["U_batt"]
    n2 = r["U_batt_b_sens"] - r["U_batt"]
    assert abs(np.corrcoef(n1, n2)[0, 1]) < 0.05


def test_noise_sigma_is_sqrt_power_times_80_hz_and_overridable():
    r = run({**BASE, "seed": 9, "noise": {"w_gb": {"additive_power": 0.05}}})
    assert np.std(r["I_batt_sens"] - r["I_batt"]) == pytest.approx(np.sqrt(0.01 * 80), rel=0.03)
    assert np.std(r["w_gb_sens"] - r["w_gb"]) == pytest.approx(np.sqrt(0.05 * 80), rel=0.03)


def test_proportional_noise_scales_with_the_signal():
    r = run({**BASE, "seed": 9, "noise": {"U_batt_b": {"additive_power": 0.0,
                                                       "proportional_power": 1e-4}}})
    rel = (r["U_batt_b_sens"] - r["U_batt"]) / r["U_batt"]
    assert np.std(rel) == pytest.approx(np.sqrt(1e-4 * 80), rel=0.03)


def test_stepping_tick_by_tick_equals_running_to_the_end():
    from plant_sim.scenario import build
    from plant_sim.simulator import Simulator
    sc = build("t", {**BASE, "seed": 4, "duration_s": 10.0})
    sim = Simulator(sc)
    rows = []
    while not sim.done:
        rows.append(sim.step())
    assert np.array(rows).tobytes() == Simulator(sc).run().data.tobytes()
