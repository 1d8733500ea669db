"""The road on board (ecu_diag/systems/road.py): Systems 2 and 3 learn the road signals'
errors before their road tests run, a fault of the EM while they learn does not enter
what they learn, and the switch ([systemN.road] enabled) is one calibration key away
from the robust tests, in the ECU and in an evaluation plan."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from bench.loop import decoded_ticks
from bench.scenarios import SYSTEM_NOISE
from ecu_diag.calibration import DEFAULT, CalibrationError, load_calibration
from ecu_diag.com import Com
from ecu_diag.systems import create
from plant_sim.scenario import build
from truckbus.dbc import load_database

CAL = load_calibration()
G = 9.81
BIAS = {"a_x": 0.1, "grade": -0.004, "m": 0.02}
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BITS = Com(load_database(), CAL["com"]["timeout_ticks"]).signal_bit


def road_calibration(systems=(2, 3)) -> dict:
    cal = copy.deepcopy(CAL)
    for s in systems:
        cal[f"system{s}"]["robust"] = True
        cal[f"system{s}"]["road"]["enabled"] = True
    return cal


def learn(system: int, raw: dict):
    """The system's road state after a run of ``raw`` and the time it learned [s]."""
    sc = build("road", {"cycle": "ftp75", "seed": 3, "noise": SYSTEM_NOISE[system], **raw})
    com, ticks, _ = decoded_ticks(sc)
    ds = create(system, road_calibration(), com.signal_bit, 1 / 80)
    st = ds.init_state()
    learned_at = None
    for t in ticks:
        ds.step(st, t.values, t.usable)
        if learned_at is None and st.road.learned:
            learned_at = t.tick / 80
    return st.road, learned_at


@pytest.mark.slow
@pytest.mark.parametrize("system", [2, 3])
def test_the_learning_finds_the_accelerometer_and_grade_biases(system):
    road, at = learn(system, {"duration_s": 150.0, "sensor_bias": BIAS})
    assert at is not None and at < 120.0
    assert road.b_a == pytest.approx(BIAS["a_x"], abs=0.02)
    # the consistency level: g b_grade - b_a, so the grade's bias is learned too
    assert (road.g_level + road.b_a) / G == pytest.approx(BIAS["grade"], abs=0.001)
    assert road.m_level == pytest.approx(40000.0 * (1 + BIAS["m"]), rel=0.005)


@pytest.mark.slow
def test_a_torque_constant_fault_while_learning_goes_to_the_em_scale_not_the_bias():
    """f_em_ki at 0.5 from the first tick: against the same run without it, kappa moves by
    about the fault (measured 0.48) and b_a by less than 0.002 m/s^2 (measured 0.001)."""
    healthy, _ = learn(2, {"duration_s": 150.0, "sensor_bias": BIAS})
    fault = [{"name": "f_em_ki", "start_s": 0.0, "magnitude": 0.5}]
    road, at = learn(2, {"duration_s": 150.0, "sensor_bias": BIAS, "faults": fault})
    assert at is not None
    assert road.kappa - healthy.kappa == pytest.approx(0.5, abs=0.1)
    assert road.b_a == pytest.approx(healthy.b_a, abs=0.002)

def test_the_road_tests_run_only_with_the_road_on_board():
    off = create(2, CAL, BITS, 1 / 80)
    on = create(2, road_calibration(), BITS, 1 / 80)
    assert "T6" not in off.test_names and "f_a_x_sens" not in off.faults
    assert {"T6", "T7"} <= set(on.test_names) and "f_a_x_sens" in on.faults
    three = create(3, road_calibration(), BITS, 1 / 80)
    assert "T7" not in three.test_names and {"T8", "T9"} <= set(three.test_names)


def test_the_road_without_the_robust_tests_is_refused_by_name(tmp_path):
    text = Path(str(DEFAULT)).read_text()
    i = text.index("[system2.road]")
    text = text[:i] + text[i:].replace("enabled = false", "enabled = true", 1)
    i = text.index("[system2]")
    text = text[:i] + text[i:].replace("robust = true", "robust = false", 1)
    (tmp_path / "c.toml").write_text(text)
    with pytest.raises(CalibrationError, match=r"c\.toml: system2\.road\.enabled: .*system2\.robust = true"):
        load_calibration(tmp_path / "c.toml")


def test_a_plan_runs_the_road_signals_faults_only_with_the_road_on_board(tmp_path):
    from bench.plan import expand, load_plan
    from bench.runner import job_calibration
    studies = ""
    for diagnosis in ("road", "robust"):
        studies += (f"[[study]]\nname = '{diagnosis}'\ndraw_name = 'x'\nsystems = [1, 2, 3]\n"
                    f"diagnosis = '{diagnosis}'\nscenarios = ['{SCENARIOS}/road/f_a_x_sens.toml', "
                    f"'{SCENARIOS}/paper/fault_free.toml']\nseeds = {{first = 1, count = 1}}\n")
    (tmp_path / "plan.toml").write_text(studies)
    road, robust = (expand(st, "digest") for st in load_plan(tmp_path / "plan.toml"))
    faulty = [j for j in road if j.scenario.get("faults")]
    assert sorted(s for j in faulty for s in j.systems) == [2, 3]
    assert not [j for j in robust if j.scenario.get("faults")]
    cal = job_calibration(faulty[0], CAL)
    for s in faulty[0].systems:
        assert cal[f"system{s}"]["road"]["enabled"] and cal[f"system{s}"]["robust"]
    cal = job_calibration(robust[0], CAL)
    assert not cal["system2"]["road"]["enabled"] and cal["system2"]["robust"]
