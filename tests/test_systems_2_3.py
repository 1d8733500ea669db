"""Diagnosis systems 2 and 3 through the real frame path (short runs; the whole-cycle
figures come from ecu-diag evaluate, docs/evaluation.md): the spec's tests, as
``robust = false`` runs them (the robust ones: tests/test_robust_bounds.py)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.loop import decoded_ticks, run_loop
from bench.scenarios import SYSTEM_NOISE
from ecu_diag.calibration import load_calibration
from ecu_diag.systems import create
from plant_sim.scenario import build


SPEC = load_calibration()
for _s in (1, 2, 3):
    SPEC[f"system{_s}"]["robust"] = False


def _trace(system, fault=None, magnitude=None, duration=80.0, seed=2):
    raw = {"cycle": "ftp75", "seed": seed, "duration_s": duration, "noise": SYSTEM_NOISE[system]}
    if fault:
        raw["faults"] = [{"name": fault, "start_s": 40.0, "magnitude": magnitude}]
    return run_loop(build("test", raw), system, SPEC)


@pytest.mark.parametrize("system", [2, 3])
def test_dynamic_tests_wait_3_s_after_engagement_and_10_s_more_for_the_cusum(system):
    cal = SPEC
    com, ticks, _ = decoded_ticks(build("test", {"cycle": "ftp75", "seed": 2, "duration_s": 120.0,
                                              "noise": SYSTEM_NOISE[system]}))
    d = create(system, cal, com.signal_bit, cal["com"]["tick_period"])
    state, k3 = d.init_state(), d.test_names.index("T3")
    valid, engaged, prev_gear = [], [], 0
    for t in ticks:
        valid.append(d.step(state, t.values, com.all_messages).tests[k3].valid)
        # the sensors of a tick were sampled in the gear of the tick before
        engaged.append(prev_gear >= 1 and t.values["clutch"] >= 0.5)
        prev_gear = int(round(t.values["gear"]))
    valid, engaged = np.array(valid), np.array(engaged)
    wait = round((cal[f"system{system}"]["engaged_delay_s"] + cal[f"system{system}"]["cusum_holdoff_s"])
                 / cal["com"]["tick_period"])
    starts = np.flatnonzero(np.diff(engaged.astype(int)) == 1) + 1
    ends = np.append(np.flatnonzero(np.diff(engaged.astype(int)) == -1) + 1, len(engaged))
    long_spans = 0
    for s in starts:
        e = ends[ends > s][0]
        first = np.flatnonzero(valid[s:e])
        if e - s > wait:                 # engaged long enough: valid from exactly 13 s on
            long_spans += 1
            assert first[0] == wait and valid[s + wait:e].all()
        else:
            assert not len(first)
    assert long_spans >= 2
    assert not valid[~engaged].any()


def _first_alarm_s(tr, test: str) -> float:
    return float(tr.tick[np.flatnonzero(tr.alarm[:, tr.test_names.index(test)])[0]] * tr.dt)


@pytest.mark.slow
def test_system2_power_electronics_fault_alarms_test_1_at_once():
    tr = _trace(2, "f_pe", 0.5)
    assert 40.0 <= _first_alarm_s(tr, "T1") < 41.0
    assert not tr.alarm[tr.tick * tr.dt < 40.0].any()


@pytest.mark.slow
def test_system3_voltage_sensor_fault_alarms_test_1_at_once():
    tr = _trace(3, "f_U_batt_sens_a", 20.0)
    t = tr.tick * tr.dt
    assert 40.0 <= _first_alarm_s(tr, "T1") < 41.0
    cand = tr.candidates[np.searchsorted(t, 41.0)]
    assert cand and cand & ~((1 << tr.faults.index("f_U_batt_sens_a")) |
                             (1 << tr.faults.index("f_U_batt_sens_b"))) == 0


@pytest.mark.slow
def test_system2_isolates_a_power_electronics_fault_through_its_dynamic_test_3():
    # T1 alarms at once ({f_pe, f_U_em_sens}); T3, the balance (4.2) with T_em from the
    # commanded voltage, needs valid periods with the EM working (spec: about 80 s)
    tr = _trace(2, "f_pe", 0.5, duration=200.0)
    t = tr.tick * tr.dt
    k3 = tr.test_names.index("T3")
    assert not tr.alarm[t < 40.0].any()
    assert tr.alarm[-1, k3]
    isolated = tr.candidates == 1 << tr.faults.index("f_pe")
    assert isolated[-1] and isolated[np.flatnonzero(isolated)[0]:].all()


@pytest.mark.slow
def test_system2_isolates_a_voltage_sensor_offset_through_test_1_and_its_extra_test_5():
    # T1 alarms at once ({f_pe, f_U_em_sens}); T5, the EM's voltage equation on U_em_sens,
    # sees the +20 V whole in gear, and T1 with T5 leave only f_U_em_sens
    tr = _trace(2, "f_U_em_sens", 20.0, duration=70.0)
    t = tr.tick * tr.dt
    assert not tr.alarm[t < 40.0].any()
    assert 40.0 <= _first_alarm_s(tr, "T5") < 55.0
    assert not tr.alarm[:, tr.test_names.index("T3")].any()
    isolated = tr.candidates == 1 << tr.faults.index("f_U_em_sens")
    assert isolated[-1] and isolated[np.flatnonzero(isolated)[0]:].all()
