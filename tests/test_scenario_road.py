"""Scenario keys ``repeat`` (the cycle driven several times back to back) and ``road`` (a
grade profile over the distance of the reference speed)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from plant_sim.cycles import eudc, load_cycle, repeated, with_road
from plant_sim import models
from plant_sim.models import environment_simple1
from plant_sim.scenario import ScenarioError, load_scenario

SCENARIOS = Path(__file__).parent.parent / "scenarios"
CRUISE_36 = "time_s,speed_kmh\n0,36\n200,36\n"              # 10 m/s from t = 0: d_ref = 10 t


def _scenario(tmp_path: Path, body: str, csv: str | None = None):
    if csv is not None:
        (tmp_path / "c.csv").write_text(csv)
    f = tmp_path / "scen.toml"
    f.write_text(body)
    return load_scenario(f)


def test_repeat_2_of_eudc_is_twice_as_long_and_far_and_the_same_again(tmp_path):
    one = eudc()
    sc = _scenario(tmp_path, 'cycle = "eudc"\nrepeat = 2\n')
    c = sc.cycle
    assert c.name == "eudcx2" and c.duration_s == 2 * one.duration_s == sc.duration_s
    assert c.distance_km == pytest.approx(2 * one.distance_km, rel=1e-12)
    assert len(c.time_s) == 2 * len(one.time_s) - 1 and np.all(np.diff(c.time_s) > 0)
    t = np.linspace(0.0, one.duration_s, 2001)
    v1, a1 = c.sample(t)
    v2, a2 = c.sample(t + one.duration_s)
    assert np.allclose(v1, v2, rtol=0, atol=1e-12) and np.array_equal(a1, a2)
    assert np.array_equal(v1, one.sample(t)[0])
    n = len(one.time_s)                              # the cycle's own points, copy by copy
    assert np.array_equal(c.time_s[n - 1:], one.time_s + one.duration_s)
    assert np.array_equal(c.speed_mps[n - 1:], one.speed_mps)


def test_repeat_checks_duration_against_the_repeated_cycle(tmp_path):
    assert _scenario(tmp_path, 'cycle = "eudc"\nrepeat = 2\nduration_s = 600\n').duration_s == 600
    with pytest.raises(ScenarioError, match=r"duration_s: .*<= 800"):
        _scenario(tmp_path, 'cycle = "eudc"\nrepeat = 2\nduration_s = 900\n')


def test_repeat_1_and_no_road_leave_the_cycle_as_loaded(tmp_path):
    for spec in ("eudc", "ftp75", str(SCENARIOS / "hill.csv")):
        ref = load_cycle(spec)
        for body in (f'cycle = "{spec}"\n', f'cycle = "{spec}"\nrepeat = 1\n'):
            c = _scenario(tmp_path, body).cycle
            assert c.name == ref.name and c.lines == ref.lines
            for a, b in ((c.time_s, ref.time_s), (c.speed_mps, ref.speed_mps),
                         (c.slope_rad, ref.slope_rad)):
                assert np.array_equal(a, b)


def test_road_slope_is_the_grade_where_the_reference_has_got_to(tmp_path):
    sc = _scenario(tmp_path, 'cycle = "c.csv"\n[road]\ndistance_m = [0, 500, 1000, 1500]\n'
                   "grade_percent = [0, 2.0, -1.0, 0]\n", CRUISE_36)
    c = sc.cycle
    assert c.duration_s == 200 and np.all(np.diff(c.time_s) <= 1.0)
    assert np.allclose(c.speed_mps, 10.0)
    t = np.array([0.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0, 199.5])
    grade = np.array([0.0, 1.0, 2.0, 0.5, -1.0, -0.5, 0.0, 0.0])   # at d = 10 t
    assert np.allclose(c.sample(t)[1], np.arctan(grade / 100.0), rtol=0, atol=1e-12)
    env = models.create("environment", "environment_simple1", sc.parameters()["environment"])
    v_ref, slope, *_ = environment_simple1.conditions(env.P, env.S, c.time_s, c.speed_mps,
                                                      c.slope_rad, 50.0)   # what the plant sees
    assert slope == pytest.approx(math.atan(0.02), abs=1e-12)


def test_road_distance_is_of_the_reference_including_standstill_and_acceleration(tmp_path):
    # standstill 10 s, then 1 m/s^2 to 20 m/s at 30 s (200 m), then 20 m/s: 400 m at 40 s
    c = _scenario(tmp_path, 'cycle = "c.csv"\n[road]\ndistance_m = [0, 200, 400]\n'
                  "grade_percent = [0, 3, 3]\n",
                  "time_s,speed_kmh\n0,0\n10,0\n30,72\n100,72\n").cycle
    t = np.array([5.0, 10.0, 20.0, 30.0, 35.0, 40.0, 90.0])
    grade = np.array([0.0, 0.0, 0.75, 3.0, 3.0, 3.0, 3.0])      # d = 0, 0, 50, 200, 300, 400 m
    assert np.allclose(c.sample(t)[1], np.arctan(grade / 100.0), rtol=0, atol=1e-12)
    assert np.allclose(c.sample(t)[0], np.interp(t, [0, 10, 30, 100], [0, 0, 20, 20]))


def test_road_slope_adds_to_the_cycles_own_and_a_single_point_is_a_constant_grade(tmp_path):
    csv = "time_s,speed_kmh,slope_percent\n0,36,1\n100,36,1\n"
    c = _scenario(tmp_path, 'cycle = "c.csv"\n[road]\ndistance_m = [0]\ngrade_percent = [2]\n',
                  csv).cycle
    assert np.allclose(c.slope_rad, math.atan(0.01) + math.atan(0.02), rtol=0, atol=1e-12)


def test_road_is_measured_over_the_repeated_cycle():
    c = with_road(repeated(load_cycle(str(SCENARIOS / "hill.csv")), 2), [0, 1000], [0, 4])
    assert c.duration_s == 240
    d_ref = np.concatenate([[0.0], np.cumsum(np.diff(c.time_s) * (c.speed_mps[1:]
                                                                  + c.speed_mps[:-1]) / 2)])
    grade = np.interp(d_ref, [0, 1000], [0, 4])
    hill = repeated(load_cycle(str(SCENARIOS / "hill.csv")), 2)
    own = np.interp(c.time_s, hill.time_s, hill.slope_rad)
    assert np.allclose(c.slope_rad, own + np.arctan(grade / 100.0), rtol=0, atol=1e-12)


def test_a_speed_beyond_the_truck_on_a_road_is_refused_at_its_line(tmp_path):
    with pytest.raises(ScenarioError) as exc:
        _scenario(tmp_path, 'cycle = "c.csv"\n[road]\ndistance_m = [0]\ngrade_percent = [1]\n',
                  "time_s,speed_kmh\n0,0\n10,0\n100,300\n110,0\n")
    assert "c.csv:4: reference speed 300 km/h" in str(exc.value)


ROAD = 'cycle = "eudc"\n[road]\n'


@pytest.mark.parametrize("body, where, expected", [
    ('cycle = "eudc"\nrepeat = 0\n', "repeat", "whole number >= 1"),
    ('cycle = "eudc"\nrepeat = -2\n', "repeat", "whole number >= 1"),
    ('cycle = "eudc"\nrepeat = 1.5\n', "repeat", "whole number >= 1"),
    ('cycle = "eudc"\nrepeat = true\n', "repeat", "whole number >= 1"),
    ('cycle = "eudc"\nrepeat = "2"\n', "repeat", "whole number >= 1"),
    ('cycle = "c.csv"\nrepeat = 2\n', "repeat", "ends at speed 36 km/h but starts at 0 km/h"),
    ('cycle = "eudc"\nroad = 1\n', "road", "expected a table"),
    (ROAD + "distance_m = [0]\ngrade_percent = [0]\nlength = 3\n", "road.length", "unknown key"),
    (ROAD + "distance_m = [0]\n", "road.grade_percent", "missing"),
    (ROAD + "grade_percent = [0]\n", "road.distance_m", "missing"),
    (ROAD + "distance_m = []\ngrade_percent = []\n", "road.distance_m", "increasing numbers"),
    (ROAD + "distance_m = [10, 20]\ngrade_percent = [0, 1]\n", "road.distance_m",
     "starting at 0"),
    (ROAD + "distance_m = [0, 20, 20]\ngrade_percent = [0, 1, 2]\n", "road.distance_m",
     "increasing numbers"),
    (ROAD + "distance_m = [0, 20, 10]\ngrade_percent = [0, 1, 2]\n", "road.distance_m",
     "increasing numbers"),
    (ROAD + 'distance_m = [0, "far"]\ngrade_percent = [0, 1]\n', "road.distance_m",
     "increasing numbers"),
    (ROAD + "distance_m = [0, true]\ngrade_percent = [0, 1]\n", "road.distance_m",
     "increasing numbers"),
    (ROAD + "distance_m = [0, nan]\ngrade_percent = [0, 1]\n", "road.distance_m",
     "increasing numbers"),
    (ROAD + 'distance_m = 0\ngrade_percent = [0]\n', "road.distance_m", "increasing numbers"),
    (ROAD + "distance_m = [0, 100]\ngrade_percent = [0]\n", "road.grade_percent",
     "list of 2 numbers"),
    (ROAD + "distance_m = [0]\ngrade_percent = 2\n", "road.grade_percent", "list of 1 numbers"),
    (ROAD + "distance_m = [0, 100]\ngrade_percent = [0, 31]\n", "road.grade_percent[1]",
     "<= 30.0"),
    (ROAD + "distance_m = [0, 100]\ngrade_percent = [-30.5, 0]\n", "road.grade_percent[0]",
     ">= -30.0"),
    (ROAD + 'distance_m = [0, 100]\ngrade_percent = [0, "steep"]\n', "road.grade_percent[1]",
     "expected a number"),
])
def test_bad_repeat_or_road_is_refused_with_file_key_and_expectation(tmp_path, body, where,
                                                                      expected):
    (tmp_path / "c.csv").write_text("time_s,speed_kmh\n0,0\n10,36\n")
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(f)
    msg = str(exc.value)
    assert msg.startswith(f"{f}: {where}") and expected in msg, msg
    assert "\n" not in msg


def test_road_grades_at_the_limit_are_accepted(tmp_path):
    c = _scenario(tmp_path, ROAD + "distance_m = [0, 100]\ngrade_percent = [-30, 30]\n").cycle
    assert c.slope_rad.max() == pytest.approx(math.atan(0.3))
