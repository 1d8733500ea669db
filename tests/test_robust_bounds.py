"""A robust system's bounds hold: on a plant off the ECU's model at the corners of
model.bounds, without sensor noise, every valid residual stays within its bound plus the
noise-free tolerance of tests/test_noise_free.py, where the nominal residuals break that
tolerance; for the dynamic tests of Systems 2 and 3 the truck is also heavier or lighter,
rolls harder or easier, and drives over +-3 % grades. And the truck holds still on a
grade."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from bench.loop import decoded_ticks
from ecu_diag.calibration import load_calibration
from ecu_diag.systems import create
from plant_sim.scenario import build
from plant_sim.sensors import load_sensor_specs
from plant_sim.simulator import Simulator
from test_noise_free import RATIOS, tolerance

CAL = load_calibration()
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BOUNDS = CAL["model"]["bounds"]
# the plant's parameters at two opposite corners of the bounds
CORNERS = {"high": {"R_em": 1 + BOUNDS["R_em"], "k_i": 1 + BOUNDS["k_i"],
                    "k_a": 1 - BOUNDS["k_a"], "R_i": 1 - BOUNDS["R_i"]},
           "low": {"R_em": 1 - BOUNDS["R_em"], "k_i": 1 - BOUNDS["k_i"],
                   "k_a": 1 + BOUNDS["k_a"], "R_i": 1 + BOUNDS["R_i"]}}


# ... and of the truck and its road: mass, rolling resistance, the sign of the grades
ROAD_CORNERS = {"high": (1 + BOUNDS["m"], 1 + BOUNDS["C_r"], 1.0),
                "low": (1 - BOUNDS["m"], 1 - BOUNDS["C_r"], -1.0)}
GRADES = [3.0, 3.0, -3.0, -3.0, 0.0, 3.0]      # [%], at 0, 1, 2.5, 4, 5 and 6.5 km
GRADE_AT_M = [0.0, 1000.0, 2500.0, 4000.0, 5000.0, 6500.0]


def _corner_run(name: str, road: bool):
    f = CORNERS[name]
    m = CAL["model"]
    zero = {s: {"additive_power": 0.0, "proportional_power": 0.0} for s in load_sensor_specs()[1]}
    vehicle = {"electricmotor": {k: m[k] * f[k] for k in ("R_em", "k_i", "k_a")},
               "buffer": {"R_i": m["R_i"] * f["R_i"]}}
    raw = {"cycle": "ftp75", "seed": 1, "duration_s": 600.0, "noise": zero, "vehicle": vehicle}
    if road:
        fm, fc, sign = ROAD_CORNERS[name]
        d = m["driveline"]
        vehicle["chassis"] = {"m_init": d["m_init"] * fm, "C_r": d["C_r"] * fc}
        raw["road"] = {"distance_m": GRADE_AT_M, "grade_percent": [sign * g for g in GRADES]}
    com, ticks, run = decoded_ticks(build("corner", raw))
    return com, ticks, float(np.abs(run["SoC_est"] - run["SoC"]).max())


@pytest.fixture(scope="module", params=sorted(CORNERS))
def corner(request):
    return _corner_run(request.param, road=False)


@pytest.fixture(scope="module", params=sorted(CORNERS))
def road_corner(request):
    return _corner_run(request.param, road=True)


def _worst_excess(com, ticks, soc_err, robust: bool, system: int = 1) -> dict[str, float]:
    """Per test, the largest (|r| - bound) - tolerance over its valid ticks."""
    cal = copy.deepcopy(CAL)
    sc = cal[f"system{system}"]
    sc["robust"] = robust
    for t in sc["tests"].values():          # thresholds do not matter here: no alarm
        if not t.get("road"):               # the road on board's own tests: off here
            t["nu_robust"], t["J_robust"] = t["nu"], t["J"]
    d = create(system, cal, com.signal_bit, cal["com"]["tick_period"])
    state, worst = d.init_state(), dict.fromkeys(d.test_names, -np.inf)
    for t in ticks:
        out = d.step(state, t.values, t.usable)
        for name, x in zip(d.test_names, out.tests):
            if x.valid:
                tol = tolerance(system, name, RATIOS[out.gear], soc_err)
                worst[name] = max(worst[name], abs(x.r) - x.bound - tol)
    return worst


@pytest.mark.slow
def test_system_1_residuals_stay_within_their_bounds_at_the_corners(corner):
    worst = _worst_excess(*corner, robust=True)
    assert all(w <= 0.0 for w in worst.values()), worst


@pytest.mark.slow
def test_without_the_bounds_the_same_plant_breaks_the_tolerances(corner):
    worst = _worst_excess(*corner, robust=False)
    assert {name for name, w in worst.items() if w > 0.0} == {"T2", "T3", "T4"}, worst


@pytest.mark.slow
@pytest.mark.parametrize("system, tests", [(2, ("T2", "T5")), (3, ("T2",))])
def test_the_algebraic_bounds_of_systems_2_and_3_hold_at_the_corners(corner, system, tests):
    worst = _worst_excess(*corner, robust=True, system=system)
    assert all(worst[t] <= 0.0 for t in tests), worst


DYNAMIC = {2: ("T3", "T4"), 3: ("T3", "T4", "T5", "T6", "T7")}


@pytest.mark.slow
@pytest.mark.parametrize("system", sorted(DYNAMIC))
def test_the_dynamic_tests_absorb_grades_mass_and_rolling_resistance(road_corner, system):
    robust = _worst_excess(*road_corner, robust=True, system=system)
    nominal = _worst_excess(*road_corner, robust=False, system=system)
    assert all(robust[t] <= 0.0 for t in DYNAMIC[system]), str({t: round(robust[t]) for t in DYNAMIC[system]})
    assert all(nominal[t] > 0.0 for t in DYNAMIC[system] if t != "T7"), nominal


def test_a_truck_standing_on_a_grade_is_held_with_the_brake(tmp_path):
    (tmp_path / "c.csv").write_text("time_s,speed_kmh\n0,0\n20,0\n40,20\n60,20\n70,0\n100,0\n")
    raw = {"cycle": "c.csv", "road": {"distance_m": [0.0, 2000.0], "grade_percent": [3.0, 3.0]}}
    held = Simulator(build("grade", raw, tmp_path)).run()
    rolling = Simulator(build("grade", {**raw, "vehicle": {"driver": {"v_rollback": 1.0}}},
                              tmp_path)).run()
    standing = held["v_ref"] == 0.0
    assert held["v"][standing].min() > -0.1                 # rolls back 0.05-0.1 m/s, held
    assert held["brake"][standing & (held["v"] < 0)].max() == 1.0
    assert rolling["v"][standing].min() < -0.9              # the PI alone lets it roll


def test_a_study_runs_every_system_robust_or_nominal_as_it_says(tmp_path):
    from bench.plan import expand, load_plan
    from bench.runner import run_job
    (tmp_path / "plan.toml").write_text(
        "[[study]]\nname = 'r'\nsystems = [1]\ndiagnosis = 'robust'\n"
        f"scenarios = ['{SCENARIOS}/paper/fault_free.toml']\nseeds = {{first = 1, count = 1}}\n"
        "[[study]]\nname = 'n'\nsystems = [1]\ndiagnosis = 'nominal'\n"
        f"scenarios = ['{SCENARIOS}/paper/fault_free.toml']\nseeds = {{first = 1, count = 1}}\n")
    robust, nominal = (expand(st, "digest")[0] for st in load_plan(tmp_path / "plan.toml"))
    assert robust.id != nominal.id
    for job in (robust, nominal):
        job.scenario = {**job.scenario, "duration_s": 20.0}
    rows = [run_job(job, CAL)["rows"][0] for job in (robust, nominal)]
    assert [r["robust"] for r in rows] == [True, False]
