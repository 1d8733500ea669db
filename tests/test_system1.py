"""Diagnosis system 1 (spec 4.5.1): no alarm without a fault over the whole of FTP75, and
every fault of its set isolated within 5 s through the real frame path (the virtual
bus), with its DTC confirmed."""

from __future__ import annotations

from dataclasses import replace

import pytest

from bench.summary import summarize
from bench.loop import run_loop, run_shared
from bench.scenarios import SYSTEM_NOISE
from plant_sim.scenario import build

pytestmark = pytest.mark.slow      # drives whole cycles (make check leaves it out)

FAULTS = {"f_em_ki": 0.5, "f_em_R": 0.5, "f_pe": 0.5, "f_batt_sc": 0.5, "f_U_em_sens": 20.0}


def _run(fault=None, duration=420.0, seed=1, loop=run_loop):
    raw = {"cycle": "ftp75", "seed": seed, "duration_s": duration, "noise": SYSTEM_NOISE[1]}
    if fault:
        raw["faults"] = [{"name": fault, "start_s": 400.0, "magnitude": FAULTS[fault]}]
    sc = build("test", raw)
    return summarize(loop(sc, 1), sc, 1)


def _shared(sc, system):
    return run_shared(sc, [system])[system]


@pytest.mark.slow
def test_no_alarm_over_a_fault_free_ftp75():
    """The ticks of the plant's frames decoded at once (bench.loop.run_shared), which are
    the frame path's tick for tick (tests/test_batch_codec.py), at a third of its cost."""
    row = _run(duration=1874.0, seed=7, loop=_shared)
    assert not row["false_alarm"] and row["confirmed_dtcs"] == []


@pytest.mark.slow
@pytest.mark.parametrize("fault", list(FAULTS))
def test_each_fault_is_detected_isolated_and_its_dtc_confirmed(fault):
    row = _run(fault, duration=430.0)
    assert not row["false_alarm"]
    assert row["detection_time_s"] is not None and row["detection_time_s"] - 400 < 5.0
    assert row["first_isolation_time_s"] is not None
    assert row["first_isolation_time_s"] - 400 < 5.0
    assert row["isolation_time_s"] == row["first_isolation_time_s"]     # it stays (latched)
    assert [c["dtc"] for c in row["confirmed_dtcs"]] == [fault]


def test_the_scenario_helper_keeps_the_system_noise():
    sc = replace(build("t", {"cycle": "eudc", "noise": SYSTEM_NOISE[2]}), seed=3)
    assert sc.noise == {"w_gb": {"additive_power": 0.05}}
