"""The road sensors (a_x, grade, m), an addition to the spec's sensor sets: their true
quantities from the plant, their error models, biases and faults, and that adding them
changed nothing else the plant computes."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from plant_sim import road_sensors, simulator
from plant_sim.energy import energy_balance
from plant_sim.road_sensors import load_road_specs, pitch_gradient
from plant_sim.scenario import ScenarioError, build
from plant_sim.simulator import Simulator

ROAD = load_road_specs()
DT = 1 / 80
G = 9.81
HILL = {"distance_m": [0, 150, 3000, 3300], "grade_percent": [0, 8.0, 8.0, -6.0]}


def run(raw: dict, where: str = "test"):
    return Simulator(build(where, {"cycle": "ftp75", "seed": 4, **raw})).run()


@pytest.fixture(scope="module")
def hilly():
    """300 s of FTP75 over an 8 % hill, with every road sensor's bias and a fault."""
    return run({"duration_s": 300, "road": HILL,
                "sensor_bias": {"a_x": 0.12, "grade": -0.004, "m": 0.025},
                "faults": [{"name": "f_a_x_sens", "start_s": 250.0, "magnitude": 0.5}]})


def test_the_specs_are_in_the_data_file_with_units_and_sources():
    assert list(ROAD) == ["a_x", "grade", "m"]
    assert {s.fault for s in ROAD.values()} == {"f_a_x_sens", "f_grade_sens", "f_m_sens"}
    import tomllib
    from plant_sim.params import DATA
    raw = tomllib.loads((DATA / "sensors.toml").read_text())["road_sensor"]
    for name, s in raw.items():
        assert s["source"]
        for key, e in s.items():
            if isinstance(e, dict):
                assert set(e) == {"value", "unit", "source"} and e["unit"] and e["source"], key
    # sigma of the accelerometer's white noise from its noise density over the sampled band
    assert ROAD["a_x"].sigma == pytest.approx(35e-6 * 9.80665 * math.sqrt(40), rel=1e-3)
    assert pitch_gradient() == pytest.approx(4 * 1.5 / (2 * math.pi * 1.5 * 3.7) ** 2, rel=0.01)


def test_adding_the_road_sensors_changed_no_other_column(monkeypatch):
    """The same run without any road sensor: every column they share, bit for bit (the
    spec's sensors draw their noise from streams of their own names)."""
    raw = {"duration_s": 120, "road": HILL, "noise": {"w_gb": {"additive_power": 0.05}},
           "faults": [{"name": "f_U_em_sens", "start_s": 60.0, "magnitude": 20.0}]}
    full = run(raw)
    monkeypatch.setattr(simulator, "load_road_specs", lambda rate: {})
    bare = run(raw)
    assert [n for n in full.names if n not in bare.names] == ["a_x_sens", "grade_sens", "m_sens"]
    for n in bare.names:
        assert np.array_equal(full[n], bare[n]), n


def test_the_true_quantities(hilly):
    a, v, slope = hilly["a"], hilly["v"], hilly["slope"]
    # the solver's acceleration, not a difference of speeds: the two agree where the
    # tick's explicit steps are smooth
    dv = np.diff(v) / DT
    assert np.median(np.abs(dv - a[:-1])) < 0.01
    assert np.array_equal(hilly["pitch"], pitch_gradient() * a)
    assert np.allclose(hilly["a_x"], a + G * np.sin(slope + hilly["pitch"]), rtol=0, atol=1e-12)
    m = hilly["m"]
    assert m[0] == 40_000.0 and np.all(np.diff(m) <= 0)
    assert m[-1] == pytest.approx(40_000.0 - hilly["fuel_used"][-1], abs=1e-6)


def test_resolution_and_range(hilly):
    for name in ROAD:
        x = hilly[f"{name}_sens"] / ROAD[name].resolution
        assert np.allclose(x, np.rint(x), rtol=0, atol=1e-6), name
    assert np.abs(hilly["a_x_sens"]).max() <= ROAD["a_x"].range


def test_the_accelerometer_low_pass_bias_and_fault(hilly):
    t, err = hilly["time_s"], hilly["a_x_sens"] - hilly["a_x"]
    steady = (t > 60) & (t < 240) & (np.abs(hilly["a"]) < 0.05)
    # the bias, and noise below the resolution's steps (35 ug/sqrt(Hz) through 10 Hz)
    assert np.mean(err[steady]) == pytest.approx(0.12, abs=0.01)
    assert np.std(err[steady]) < 0.02
    # the fault's offset from its start tick on
    k = int(round(250.0 / DT))
    assert np.mean(err[k:k + 800]) == pytest.approx(0.62, abs=0.03)
    assert np.mean(err[k - 800:k]) == pytest.approx(0.12, abs=0.03)
    # the cluster's low-pass: a step of acceleration reaches the reading 63 % after 16 ms
    alpha = 1 - math.exp(-2 * math.pi * 10 * DT)
    lp = np.zeros_like(hilly["a_x"])
    lp[0] = hilly["a_x"][0]
    for i in range(1, len(lp)):
        lp[i] = lp[i - 1] + alpha * (hilly["a_x"][i] - lp[i - 1])
    assert np.corrcoef(hilly["a_x_sens"][:k], lp[:k])[0, 1] > \
        np.corrcoef(hilly["a_x_sens"][:k], hilly["a_x"][:k])[0, 1]


def test_the_grade_is_sampled_once_a_second_and_held_half_a_second_late(hilly):
    g = hilly["grade_sens"]
    changes = np.flatnonzero(np.diff(g)) + 1
    assert len(changes) > 200 and np.all((changes - 40) % 80 == 0)
    # the value shown from tick 40 + 80 j on is the sample of tick 80 j
    slope = hilly["slope"]
    on_hill = (hilly["time_s"] > 60) & (hilly["time_s"] < 240)
    err = g - slope[np.maximum(0, (np.arange(len(g)) - 40) // 80 * 80)]
    assert np.mean(err[on_hill]) == pytest.approx(-0.004, abs=0.0006)
    assert np.std(err[on_hill]) == pytest.approx(ROAD["grade"].sigma, rel=0.3)


def test_the_mass_is_a_relative_reading_each_second(hilly):
    m, ms = hilly["m"], hilly["m_sens"]
    changes = np.flatnonzero(np.diff(ms)) + 1
    assert np.all(changes % 80 == 0)
    rel = ms[::80] / m[::80] - 1
    assert np.mean(rel) == pytest.approx(0.025, abs=0.0015)
    assert np.std(rel) == pytest.approx(ROAD["m"].sigma, rel=0.3)


def test_a_run_is_the_same_tick_by_tick_and_for_the_same_seed():
    raw = {"duration_s": 30, "road": HILL, "sensor_bias": {"m": -0.01},
           "faults": [{"name": "f_grade_sens", "start_s": 10.0, "magnitude": 0.02}]}
    whole = run(raw)
    assert np.array_equal(whole.data, run(raw).data)
    sim = Simulator(build("test", {"cycle": "ftp75", "seed": 4, **raw}))
    rows = [sim.step() for _ in range(sim.n_ticks)]
    assert np.array_equal(np.array(rows), whole.data)
    other = run({**raw, "seed": 5})
    i = whole.names.index("grade_sens")
    assert not np.array_equal(whole.data[:, i], other.data[:, i])


def test_the_heaviest_truck_up_the_steepest_grade():
    """44 t up 8 % for 3 km: it falls behind the cycle, nothing breaks, the energy balance
    closes and the sensors read the hill."""
    r = Simulator(build("test", {
        "cycle": str(Path(__file__).resolve().parent.parent / "scenarios" / "cycles"
                     / "highway_cruise.csv"),
        "duration_s": 400, "seed": 2, "road": {"distance_m": [0, 100, 3100, 3200],
                                              "grade_percent": [0, 8.0, 8.0, 0]},
        "vehicle": {"chassis": {"m_init": 44_000.0}}})).run()
    balance = energy_balance(r.energy, *r.kinetic_energy)
    assert abs(balance["relative_error"]) < 1e-3
    assert balance["slope_work"] > balance["rolling_loss"] > 0         # the hill is the load
    t = r["time_s"]
    climbing = (r["slope"] > 0.079) & (t > 100)
    assert climbing.sum() > 80 * 60
    assert np.max(r["v_ref"][climbing] - r["v"][climbing]) > 5       # it falls behind
    assert np.all(np.isfinite(r.data))
    assert np.median(r["a_x_sens"][climbing]) == pytest.approx(G * math.sin(math.atan(0.08)),
                                                               abs=0.05)
    assert np.median(r["grade_sens"][climbing]) == pytest.approx(math.atan(0.08), abs=0.003)
    assert np.median(r["m_sens"]) == pytest.approx(44_000, rel=0.01)


@pytest.mark.parametrize("raw, message", [
    ({"sensor_bias": {"a_x": 0.2}}, "sensor_bias.a_x: 0.2 m/s^2 is beyond the sensor's stated "
                                     "error of +-0.1471 m/s^2"),
    ({"sensor_bias": {"grade": -0.01}}, "sensor_bias.grade: -0.01 rad is beyond"),
    ({"sensor_bias": {"m": 0.05}}, "sensor_bias.m: 0.05 is beyond the sensor's stated error of "
                                   "+-0.03 (a fraction of the reading"),
    ({"sensor_bias": {"m": "2 %"}}, "sensor_bias.m: expected a number, got '2 %'"),
    ({"sensor_bias": {"speed": 0.1}}, "sensor_bias.speed: unknown road sensor; expected one of "
                                      "a_x, grade, m"),
    ({"sensor_bias": 0.1}, "sensor_bias: expected a table of road sensors"),
    ({"noise": {"a_x": {"additive_power": 0.1}}}, "noise.a_x: a road sensor's error is its bias"),
    ({"faults": [{"name": "f_m_sens", "start_s": 1.0, "magnitude": 20000.0}]},
     "faults[0].magnitude: expected a number >= -15000.0 and <= 15000.0, got 20000.0"),
    ({"faults": [{"name": "f_grade_sens", "start_s": 1.0, "magnitude": 0.3}]},
     "faults[0].magnitude: expected a number >= -0.19"),
])
def test_bad_road_entries_are_refused_in_one_line(raw, message):
    with pytest.raises(ScenarioError) as e:
        build("sc.toml", {"cycle": "ftp75", **raw})
    assert str(e.value).startswith("sc.toml: ") and message in str(e.value)
    assert "\n" not in str(e.value)


@pytest.mark.slow
def test_the_cli_refuses_a_bias_beyond_the_stated_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('cycle = "ftp75"\n[sensor_bias]\na_x = 0.5\n')
    p = subprocess.run([sys.executable, "-m", "plant_sim", "run", str(bad)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().count("\n") == 0 and f"{bad}: sensor_bias.a_x:" in p.stderr


def test_a_malformed_data_file_is_refused_by_key(monkeypatch):
    good = road_sensors._sensor_file()
    bad = {**good, "road_sensor": {**good["road_sensor"],
                                   "m": {**good["road_sensor"]["m"], "latency": 0.5}}}
    road_sensors._specs.cache_clear()
    monkeypatch.setattr(road_sensors, "_sensor_file", lambda: bad)
    try:
        with pytest.raises(road_sensors.RoadSensorError, match=r"road_sensor\.m\.latency: expected"):
            load_road_specs()
    finally:
        road_sensors._specs.cache_clear()
