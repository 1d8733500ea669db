"""Scenario files: good ones load, bad ones are refused before anything runs, with one
message naming the file, the key path and what is expected."""

from __future__ import annotations

from pathlib import Path

import pytest

from plant_sim.scenario import ScenarioError, load_scenario

SCENARIOS = Path(__file__).parent.parent / "scenarios"


@pytest.mark.parametrize("path", sorted(SCENARIOS.rglob("*.toml")), ids=lambda p: p.name)
def test_shipped_scenarios_load(path):
    sc = load_scenario(path)
    assert sc.duration_s > 0


def test_example_scenario_applies_its_overrides():
    sc = load_scenario(SCENARIOS / "example_hill.toml")
    p = sc.parameters()
    assert p["controller"]["SoC_ref"] == 0.45 and p["buffer"]["SoC_init"] == 0.55
    assert sc.faults[0].name == "f_U_em_sens" and sc.cycle.slope_rad.max() > 0
    assert sc.noise == {"w_gb": {"additive_power": 0.05}}


GOOD = 'cycle = "eudc"\n'


@pytest.mark.parametrize("body, where, expected", [
    (GOOD + "colour = 1\n", "colour", "unknown key"),
    ('cycle = 3\n', "cycle", "expected a string"),
    ('cycle = "wltp"\n', "cycle", "unknown cycle 'wltp'"),
    ('seed = 1\n', "cycle", "missing"),
    (GOOD + "seed = -1\n", "seed", "whole number >= 0"),
    (GOOD + 'seed = "one"\n', "seed", "whole number >= 0"),
    (GOOD + "duration_s = 0\n", "duration_s", "> 0.0"),
    (GOOD + "duration_s = 500\n", "duration_s", "<= 400"),
    (GOOD + "[noise.w_x]\nadditive_power = 1\n", "noise.w_x", "unknown sensor"),
    (GOOD + "[noise.w_gb]\npower = 1\n", "noise.w_gb.power", "unknown key"),
    (GOOD + "[noise.w_gb]\nadditive_power = -1\n", "noise.w_gb.additive_power", ">= 0"),
    (GOOD + '[[faults]]\nname = "f_x"\nstart_s = 1\nmagnitude = 1\n', "faults[0].name",
     "unknown fault 'f_x'"),
    (GOOD + '[[faults]]\nname = "f_pe"\nstart_s = 1\n', "faults[0].magnitude", "missing"),
    (GOOD + '[[faults]]\nname = "f_pe"\nstart_s = 450\nmagnitude = 0.5\n', "faults[0].start_s",
     "not before the end of the run"),
    (GOOD + '[[faults]]\nname = "f_batt_sc"\nstart_s = 1\nmagnitude = 1.5\n',
     "faults[0].magnitude", "<= 1.0"),
    (GOOD + '[[faults]]\nname = "f_pe"\nstart_s = "soon"\nmagnitude = 0.5\n',
     "faults[0].start_s", "expected a number"),
    (GOOD + "[vehicle.chassis]\nmass = 1\n", "vehicle.chassis.mass", "unknown parameter"),
    (GOOD + "[vehicle.wings]\nspan = 1\n", "vehicle.wings", "unknown section"),
    (GOOD + "[vehicle.controller]\nSoC_ref = 2.0\n", "vehicle.controller.SoC_ref", "out of range"),
    (GOOD + '[vehicle.chassis]\nm_init = "heavy"\n', "vehicle.chassis.m_init", "expected a number"),
    (GOOD + "[vehicle.solver]\nsubsteps = 2.5\n", "vehicle.solver.substeps", "whole number"),
    (GOOD + "[vehicle.gearbox]\nratios = [1, 2]\n", "vehicle.gearbox.ratios", "list of 12 numbers"),
    ("cycle = \n", "", "not valid TOML"),
])
def test_bad_scenario_is_refused_with_file_key_and_expectation(tmp_path, body, where, expected):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    msg = str(exc.value)
    assert msg.startswith(str(f)) and where in msg and expected in msg, msg
    assert "\n" not in msg


def test_missing_scenario_file_is_named(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")
