"""Diagnosis System 3 in C (src/system3.c over src/diagnosis.c, through binding.CSystem3)
against ecu_diag.systems.system3.System3, tick for tick, on the decoded ticks of short
plant runs with System 3's noise (bench.scenarios.SYSTEM_NOISE): fault-free FTP75 for
120 s, and each of System 3's faults from 40 s in 100 s runs, and the f_batt_sc run's
frames through the Python Com with PLANT_BATTERY and then PLANT_DRIVER missing past the
timeout while the dynamic tests are valid; with the shipped calibration (robust, with
exoneration) and with it made nominal (``robust = false``, a library built from its own
generated files).

The double build gives the Python's every residual, bound, T and T/J within 1e-9 relative
(1e-9 absolute near zero; measured: equal, bit for bit), the same valid flags, alarms,
candidates and gears, and the same state after every tick (the filters, the residual
filters' states, T4's four, the speed filters, the SoC low-pass, the engaged counter, the
fuel used). The float build gives the same
candidates at the end of every run and alarm onsets within ONSET_TICKS of the Python's,
with T/J within FLOAT_TJ (measured, in the comments)."""

from __future__ import annotations

from pathlib import Path

import pytest

from corelib import (DT, SIGNAL_BIT, TIMEOUT, Runs, double_run, float_runs,
                     float_summary, libraries as build_libraries, reports_once,
                     same_event_memory, same_tests, timeouts_invalidate)
from ecu_diag.core.binding import Core
from ecu_diag.isolation import candidates
from ecu_diag.systems import create

FAULTS = {"f_em_ki": 0.5, "f_em_R": 0.5, "f_pe": 0.5, "f_batt_sc": 0.5, "f_U_batt_sens_a": 20.0,
          "f_U_batt_sens_b": 20.0, "f_w_gb_sens": 10.0}
# the timeout run: (message, first tick, ticks) of frames not sent
RUNS = Runs(3, FAULTS, [("PLANT_BATTERY", 4000, TIMEOUT + 5), ("PLANT_DRIVER", 6100, TIMEOUT + 9)])
# The float build, largest differences from the Python (double) measured over the 7 runs
# and both calibrations, and what the test allows:
ONSET_TICKS = 1                         # alarm onsets (see the float test's print)
# |d(T/J)| while T/J <= 1 (absolute) and beyond (relative): measured 3.9e-3 and 3.6e-3
# (robust; T5), 6.2e-3 and 5.7e-3 (nominal; T3): the dynamic tests' residuals are
# differences of terms of thousands of N m, their nu a few N m
FLOAT_TJ = {"robust": (1e-2, 1e-2), "nominal": (1.5e-2, 1.5e-2)}
# the candidates each run ends with (the Python's, measured): the robust tests, which absorb
# model.bounds, mostly do not isolate these faults in 60 s (T2 alone alarms for f_em_R, f_pe
# and f_w_gb_sens); the fault-free run ends with none
_T2 = ("f_em_R", "f_pe", "f_batt_sc", "f_U_batt_sens_b", "f_w_gb_sens")
ENDS = {("robust", "f_em_ki"): (), ("nominal", "f_em_ki"): ("f_em_ki", "f_pe"),
        ("robust", "f_em_R"): _T2, ("nominal", "f_em_R"): ("f_em_R",),
        ("robust", "f_pe"): _T2, ("nominal", "f_pe"): ("f_pe",),
        ("robust", "f_batt_sc"): ("f_pe", "f_batt_sc", "f_U_batt_sens_b"),
        ("nominal", "f_batt_sc"): ("f_batt_sc",),
        ("robust", "f_U_batt_sens_a"): ("f_U_batt_sens_a",),
        ("nominal", "f_U_batt_sens_a"): ("f_U_batt_sens_a",),
        ("robust", "f_U_batt_sens_b"): ("f_U_batt_sens_b",),
        ("nominal", "f_U_batt_sens_b"): ("f_U_batt_sens_b",),
        ("robust", "f_w_gb_sens"): _T2, ("nominal", "f_w_gb_sens"): ("f_pe", "f_w_gb_sens"),
        ("robust", "timeout"): ("f_em_R", "f_pe", "f_batt_sc", "f_U_batt_sens_b"),
        ("nominal", "timeout"): ("f_batt_sc",)}


@pytest.fixture(scope="module")
def libraries(tmp_path_factory) -> dict[str, tuple[dict, Path]]:
    return build_libraries(3, tmp_path_factory.mktemp("nominal3"))


def _expected(py, calibration: str, run: str) -> int:
    if run == "fault_free":
        return 0
    return sum(1 << py.faults.index(f) for f in ENDS[(calibration, run)])


def test_the_generated_tests_read_what_the_python_tests_read(libraries):
    same_tests(3, libraries)


@pytest.mark.parametrize("calibration", ["robust", "nominal"])
@pytest.mark.parametrize("run", RUNS.names)
def test_the_double_build_gives_the_pythons_outputs_and_state(libraries, calibration, run):
    cal, directory = libraries[calibration]
    py = create(3, cal, SIGNAL_BIT, DT)
    steps, worst = double_run(3, cal, Core("double", directory, cal), RUNS.ticks(run),
                              f"{run} {calibration}")
    outputs = [p for p, _ in steps]
    cleared = sum(p.candidates != candidates(p.alarmed, py.masks, py.all_faults) for p in outputs)
    shadowed = sum(any(d.shadow) for _, d in steps)
    print(f"\n{run} {calibration} double: largest difference {worst:.3g} relative, "
          f"{shadowed} ticks with a shadow CUSUM above 0, {cleared} with a candidate cleared")
    assert outputs[-1].candidates == _expected(py, calibration, run)
    # the dynamic tests ran: valid on some ticks of every run
    assert all(any(o.tests[k].valid for o in outputs)
               for k, name in enumerate(py.test_names) if name in py.dynamic)
    if run == "timeout":
        timeouts_invalidate(3, cal, RUNS, outputs)
        # the messages time out while the dynamic model is valid (T3 valid the tick before)
        k3 = py.test_names.index("T3")
        assert all(outputs[first - 1].tests[k3].valid for _, first, _ in RUNS.drops)


@pytest.mark.parametrize("calibration", ["robust", "nominal"])
def test_the_float_build_gives_the_same_decisions(libraries, calibration):
    cal, directory = libraries[calibration]
    m = float_runs(3, cal, Core("float", directory, cal), RUNS, ONSET_TICKS)
    print(float_summary(calibration, m))
    assert m["tj_small"] <= FLOAT_TJ[calibration][0] and m["tj_beyond"] <= FLOAT_TJ[calibration][1]


def test_the_report_call_hands_on_each_ticks_outputs_once(libraries):
    reports_once(3, libraries["robust"][1], RUNS.ticks("f_U_batt_sens_b")[:600])


def test_an_ecu_with_the_c_system_keeps_the_pythons_event_memory(libraries):
    """CSystem3 in place of System3 (ecu.Ecu's diagnoser): the same frames out, the same
    DTCs, confirmed at the same ticks."""
    cal, directory = libraries["robust"]
    python = same_event_memory(3, cal, directory, RUNS.ticks("f_U_batt_sens_b"))
    assert python and {d["name"] for d in python} == {"f_U_batt_sens_b"}, python
