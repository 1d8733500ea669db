"""The operating envelopes (bench/data/envelope.toml and envelope_narrow.toml) and the
draws across them (bench/draws.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from bench.draws import DEFAULT, NARROW, EnvelopeError, draw_scenario, load_envelope
from plant_sim.road_sensors import load_road_specs
from plant_sim.scenario import build

ROOT = Path(__file__).resolve().parent.parent
ROAD = load_road_specs()


def test_the_wide_envelope_ranges():
    env = load_envelope(DEFAULT)
    assert env.grade_percent == 8.0 and env.segment_m == (100.0, 3000.0)
    assert env.absolute == {"chassis.m_init": (15000.0, 44000.0)}
    assert "chassis.m_init" not in env.mismatch_percent
    narrow = load_envelope(NARROW)
    # everything else as the narrow envelope has it
    assert {k: v for k, v in narrow.mismatch_percent.items() if k != "chassis.m_init"} \
        == env.mismatch_percent
    assert (env.cycles, env.controller, env.fault_share, env.start_fraction) == \
        (narrow.cycles, narrow.controller, narrow.fault_share, narrow.start_fraction)
    # the narrow envelope's faults, and the road sensors' (drawn for the road on board only)
    road_faults = {s.fault for s in ROAD.values()}
    assert {k: v for k, v in env.faults.items() if k not in road_faults} == narrow.faults
    assert road_faults <= set(env.faults)
    assert env.sensor_bias == {n: s.bias_max for n, s in ROAD.items()}
    assert narrow.grade_percent == 3.0 and narrow.segment_m == (300.0, 1500.0)
    assert narrow.absolute == {} and narrow.sensor_bias == {}


@pytest.mark.slow
def test_draws_across_the_wide_envelope_stay_within_it():
    env = load_envelope(DEFAULT)
    masses, grades, lengths = [], [], []
    for i in range(300):
        raw, draw = draw_scenario(env, "envelope", i)
        m = raw["vehicle"]["chassis"]["m_init"]
        assert 15000.0 <= m <= 44000.0 and draw["absolute"] == {"chassis.m_init": m}
        assert "chassis.m_init" not in draw["mismatch_percent"]
        for name, b in raw["sensor_bias"].items():
            assert abs(b) <= ROAD[name].bias_max
        assert raw["sensor_bias"] == draw["sensor_bias"] and set(raw["sensor_bias"]) == set(ROAD)
        d, g = raw["road"]["distance_m"], raw["road"]["grade_percent"]
        lengths += [b - a for a, b in zip(d, d[1:])]
        grades += g
        masses.append(m)
    assert min(masses) < 17000 and max(masses) > 42000
    assert max(map(abs, grades)) <= 8.0 and max(map(abs, grades)) > 7.9
    assert 99.9 <= min(lengths) < 150 and 2900 < max(lengths) <= 3000.1
    # a draw is a scenario the plant takes, its biases among it
    raw, _ = draw_scenario(env, "envelope", 7)
    sc = build("draw 7", raw, env.base_dir)
    assert sc.sensor_bias == raw["sensor_bias"]
    assert sc.parameters()["chassis"]["m_init"] == raw["vehicle"]["chassis"]["m_init"]


@pytest.mark.slow
def test_the_narrow_envelope_draws_what_the_committed_robustness_results_ran():
    """Every envelope row of docs/results/robustness.json (plans/robustness.toml) holds the
    draw it ran: the narrow envelope draws it again, number for number."""
    rows = json.loads((ROOT / "docs" / "results" / "robustness.json").read_text())
    env = load_envelope(NARROW)
    seen = {}
    for r in rows:
        if r["study"].startswith("envelope_"):
            seen[r["draw"]["index"]] = r["draw"]
    assert len(seen) >= 200
    for i, draw in seen.items():
        assert draw_scenario(env, "envelope", i)[1] == draw, i
    plan = (ROOT / "plans" / "robustness.toml").read_text()
    assert plan.count('envelope = "../bench/data/envelope_narrow.toml"') == 2


MASS = '"chassis.m_init" = [15000.0, 44000.0]'
BIAS = 'sensors = ["a_x", "grade", "m"]'


@pytest.mark.parametrize("change, message", [
    ((MASS, '"chassis.m_init" = [15000.0]'), "absolute.chassis.m_init: expected [lo, hi]"),
    ((MASS, '"chassis.mass" = [1.0, 2.0]'), "absolute.chassis.mass: not a truck parameter"),
    ((BIAS, 'sensors = ["a_x", "speed"]'), "sensor_bias.sensors: 'speed' is not a road sensor"),
    ((BIAS, 'sensors = "a_x"'), "sensor_bias: expected sensors = [road sensors]"),
    (("[road]\n", "[roads]\n"), "roads: unknown key"),
])
def test_a_bad_envelope_is_refused_by_file_and_key(tmp_path, change, message):
    text = DEFAULT.read_text()
    assert change[0] in text
    bad = tmp_path / "envelope.toml"
    bad.write_text(text.replace(change[0], change[1], 1)
                   .replace('"../../scenarios', f'"{ROOT}/scenarios'))
    with pytest.raises(EnvelopeError) as e:
        load_envelope(bad)
    assert str(e.value).startswith(f"{bad}: ") and message in str(e.value)


def test_a_parameter_is_drawn_one_way(tmp_path):
    text = DEFAULT.read_text().replace("[mismatch_percent]",
                                       '[mismatch_percent]\n"chassis.m_init" = 5.0')
    bad = tmp_path / "envelope.toml"
    bad.write_text(text.replace('"../../scenarios', f'"{ROOT}/scenarios'))
    with pytest.raises(EnvelopeError, match="absolute.chassis.m_init: also in mismatch_percent"):
        load_envelope(bad)


def test_the_grade_bound_of_the_wide_envelope():
    """What the road sensors' bus ranges are made for: the steepest grade's angle."""
    assert math.atan(load_envelope(DEFAULT).grade_percent / 100) == pytest.approx(0.0798, abs=1e-4)
