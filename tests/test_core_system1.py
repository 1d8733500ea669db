"""Diagnosis System 1 in C (src/system1.c over src/diagnosis.c, through binding.CSystem1)
against ecu_diag.systems.system1.System1, tick for tick, on the decoded ticks of short
plant runs: fault-free FTP75 for 120 s, and each of f_batt_sc, f_em_R, f_U_em_sens, f_pe
and f_em_ki from 40 s in 100 s runs (System 1's noise), and the f_batt_sc run's frames
through the Python Com with PLANT_BATTERY and then PLANT_DRIVER missing past the timeout;
with the shipped calibration (robust) and with it made nominal (``robust = false``, a
library built from its own generated files).

The double build gives the Python's every residual, bound, T and T/J within 1e-9 relative
(1e-9 absolute near zero; measured: equal, bit for bit), the same valid flags, alarms,
candidates and gears, and the same state after every tick. The float build gives the same
valid flags, gears and candidates on every tick, and alarm onsets no tick apart (allowed: one),
with T/J within FLOAT_TJ, the residuals within FLOAT_R and the bounds within FLOAT_BOUND
of the Python's (measured, in the comments). The reporting call hands on each tick's
outputs once, and an Ecu with
CSystem1 as its diagnoser keeps the Python's event memory. And the shared step alone
(diag_step) equals base.py's on seeded random residuals with the settings of all three
systems, robust (with exoneration), nominal and unlatched."""

from __future__ import annotations

import copy
import ctypes
import math
import random
from pathlib import Path

import pytest

from corelib import (CAL, COM_NAMES, DT, SIGNAL_BIT, TIMEOUT, Runs, double_run, float_runs,
                     float_summary, libraries as build_libraries, reports_once,
                     same_event_memory, same_tests, snapshot, timeouts_invalidate)
from ecu_diag.core.binding import Core
from ecu_diag.diagnoser import Outputs
from ecu_diag.isolation import candidates
from ecu_diag.systems import create

FAULTS = {"f_batt_sc": 0.5, "f_em_R": 0.5, "f_U_em_sens": 20.0, "f_pe": 0.5, "f_em_ki": 0.5}
# the timeout run: (message, first tick, ticks) of frames not sent
ALL_MESSAGES = (1 << len(COM_NAMES)) - 1
RUNS = Runs(1, FAULTS, [("PLANT_BATTERY", 3600, TIMEOUT + 5), ("PLANT_DRIVER", 4400, TIMEOUT + 9)])
# The float build, largest differences from the Python (double) measured over the 7 runs
# and both calibrations, and what the test allows (about twice as much):
ONSET_TICKS = 1                         # alarm onsets: 0 ticks apart in all 24
FLOAT_TJ = (2e-5, 1e-4)                 # |T/J| <= 1: 1.0e-5 absolute; beyond: 5.5e-5 relative
FLOAT_R = {"T1": 5e-5,                  # [V]     1.5e-5 (U_em's float rounding: 600 V 2^-24)
           "T2": 5e-4,                  # [N m]   1.6e-4 of its terms' ~4000 N m
           "T3": 3e-4,                  # [A]     1.0e-4
           "T4": 5e-2}                  # [N m V] 2.1e-2 of its terms' ~1e5 N m V
FLOAT_BOUND = {"T1": 0.0, "T2": 6e-5,   # robust: 0, 2.7e-5 N m,
               "T3": 3e-5, "T4": 1.5e-3}    # 1.5e-5 A, 6.6e-4 N m V (nominal: all 0)


@pytest.fixture(scope="module")
def libraries(tmp_path_factory) -> dict[str, tuple[dict, Path]]:
    return build_libraries(1, tmp_path_factory.mktemp("nominal"))


@pytest.mark.slow
def test_the_generated_tests_read_what_the_python_tests_read(libraries):
    same_tests(1, libraries)


@pytest.mark.slow
@pytest.mark.parametrize("calibration", ["robust", "nominal"])
@pytest.mark.parametrize("run", RUNS.names)
def test_the_double_build_gives_the_pythons_outputs_and_state(libraries, calibration, run):
    cal, directory = libraries[calibration]
    steps, worst = double_run(1, cal, Core("double", directory), RUNS.ticks(run),
                              f"{run} {calibration}")
    outputs = [p for p, _ in steps]
    print(f"\n{run} {calibration} double: largest difference {worst:.3g} relative")
    # what the run is for: the fault isolated at its end, no alarm without one
    py = create(1, cal, SIGNAL_BIT, DT)
    fault = "f_batt_sc" if run == "timeout" else run
    assert outputs[-1].candidates == (0 if run == "fault_free" else 1 << py.faults.index(fault))
    if run == "timeout":
        timeouts_invalidate(1, cal, RUNS, outputs)


@pytest.mark.slow
@pytest.mark.parametrize("calibration", ["robust", "nominal"])
def test_the_float_build_gives_the_same_decisions(libraries, calibration):
    cal, directory = libraries[calibration]
    m = float_runs(1, cal, Core("float", directory), RUNS, ONSET_TICKS)
    print(float_summary(calibration, m) + "; |d bound| "
          + ", ".join(f"{n} {v:.3g}" for n, v in m["dbound"].items()))
    assert m["flips"] == 0                  # the same candidates, gears and valid flags on every tick
    assert m["tj_small"] <= FLOAT_TJ[0] and m["tj_beyond"] <= FLOAT_TJ[1], m
    assert all(m["dr"][n] <= FLOAT_R[n] for n in FLOAT_R), m["dr"]
    assert all(m["dbound"][n] <= FLOAT_BOUND[n] for n in FLOAT_BOUND), m["dbound"]


def test_the_report_call_hands_on_each_ticks_outputs_once(libraries):
    returned = reports_once(1, libraries["robust"][1], RUNS.ticks("f_em_R")[3150:3300])
    assert returned[0].candidates == 0 and returned[-1].candidates   # the alarm and its isolation


@pytest.mark.parametrize("numeric", ["double", "float"])
def test_the_sampled_gear_rounds_and_holds_as_the_pythons(libraries, numeric):
    """The tick before's command, rounded half to even (Python's round), held to 0..12."""
    core = Core(numeric, libraries["robust"][1])
    py = create(1, CAL, SIGNAL_BIT, DT)
    cs, ps = core.diag_state_t(), py.init_state()
    core.lib.diag_init(ctypes.byref(cs))
    values = [3.0, 0.5, 1.5, 2.5, 2.4999, 11.5, 12.5, 13.0, 40.0, -0.5, -3.0, 7.0, 7.0]
    for v in values:
        c = core.lib.diag_sampled_gear(ctypes.byref(cs), v, py.n_gears)
        assert c == py.sampled_gear(ps.diag, {"gear": v}) and cs.gear_cmd == ps.diag.gear_cmd, v
    core.lib.diag_sampled_gear(ctypes.byref(cs), math.nan, py.n_gears)
    assert cs.gear_cmd == 0


# -- the shared step alone ---------------------------------------------------------------

class _Feed:
    """Seeded random residuals, bounds, fault effects, gears and timeouts for a system:
    noise below nu, and stretches where one test's residual is well above it (so tests
    alarm in turn, and a silent test can exonerate)."""

    def __init__(self, d, seed: int):
        self.d, self.rng = d, random.Random(seed)
        self.n = len(d.reads)
        self.valid = [True] * self.n
        self.gear, self.timed_out, self.loud = 0, 0, None

    def tick(self, i: int) -> None:
        d, rng = self.d, self.rng
        if rng.random() < 0.02:
            self.gear = rng.randint(0, d.n_gears)
        if i == 100:                       # T1 first: it exonerates nothing
            self.loud = 0
        elif i % 600 == 100:               # a test that can go quiet again (nu > 0)
            self.loud = rng.choice([k for k in range(d.n_tests) if min(d.nu[k]) > 0.0])
        elif i % 600 == 140:
            self.loud = None
        self.valid = [v != (rng.random() < 0.03) for v in self.valid]
        self.timed_out = (1 << rng.randrange(len(COM_NAMES)) if rng.random() < 0.03 else 0)
        order = list(d.reads)
        self.r, self.bound = [0.0] * self.n, [0.0] * self.n
        for k, name in enumerate(d.test_names):
            nu = d.nu[k][self.gear]
            i_r = order.index(name)
            self.r[i_r] = rng.gauss(0.0, 0.5 * nu) + ((2.0 * nu + d.J[k] / 20.0) if k == self.loud
                                                      else 0.0)
            self.bound[i_r] = rng.uniform(0.0, 0.3 * nu)
        self.effect = {(test, fault): rng.uniform(0.0, 20.0 * (d.nu[k][self.gear] or 1.0))
                       for k, test, fault, _, _ in d.exoneration}


def _python_fed(d, feed: _Feed):
    """The Python system ``d`` with its residuals, bounds and fault effects from feed."""
    def residuals(state, x, usable, res):
        state.diag.gear = feed.gear
        res.r[:], res.valid[:], res.bound[:] = feed.r, feed.valid, feed.bound
        res.effect[:] = [feed.effect[(test, fault)] for _, test, fault, _, _ in d.exoneration]
    d.residuals = residuals
    return d


@pytest.mark.parametrize("variant", ["shipped", "nominal", "unlatched"])
@pytest.mark.parametrize("system", [1, 2, 3])
def test_the_shared_step_equals_base_py_on_random_residuals(libraries, system, variant):
    core = Core("double", libraries["robust"][1])
    cal = copy.deepcopy(CAL)
    settings = type(getattr(core.calibration, f"system{system}").common)
    sc = settings.from_buffer_copy(getattr(core.calibration, f"system{system}").common)
    if variant == "nominal":
        cal[f"system{system}"]["robust"] = sc.robust = False
        sc.n_exoneration = 0                 # as the generator writes a nominal system
    if variant == "unlatched":
        cal[f"system{system}"]["latch_alarms"] = sc.latch_alarms = False
    d = create(system, cal, SIGNAL_BIT, DT)
    feed = _Feed(d, seed=system)
    _python_fed(d, feed)
    ps, cs = d.init_state(), core.diag_state_t()
    core.lib.diag_init(ctypes.byref(cs))
    res, out = core.diag_residuals_t(), core.diag_outputs_t()
    cleared = alarms = quiet = 0
    for i in range(4000):
        feed.tick(i)
        usable = ALL_MESSAGES & ~feed.timed_out
        p = snapshot(d.step(ps, {}, usable))
        for j, (k, test, fault, _, _) in enumerate(d.exoneration):
            res.effect[j] = feed.effect[(test, fault)]
        res.r[:feed.n], res.valid[:feed.n], res.bound[:feed.n] = feed.r, feed.valid, feed.bound
        cs.gear = feed.gear
        core.lib.diag_step(ctypes.byref(sc), ctypes.byref(cs), ctypes.byref(res),
                           usable, ctypes.byref(out))
        c = snapshot(Outputs(out.tests[:out.n_tests], out.candidates, out.alarmed, out.gear))
        assert c == p, f"system {system} {variant}, tick {i}"
        n, pd = d.n_tests, ps.diag
        assert (list(cs.T[:n]), list(cs.r[:n]), list(cs.bound[:n]), list(cs.valid[:n])) == (
            pd.T, pd.r, pd.bound, pd.valid), i
        assert (cs.failed, cs.exonerated) == (pd.failed, pd.exonerated), i
        assert list(cs.shadow[:len(d.exoneration)]) == pd.shadow, i
        quiet += alarms > 0 and p.alarmed == 0          # after an alarm, none
        alarms += p.alarmed != 0
        cleared += p.candidates != candidates(p.alarmed, d.masks, d.all_faults)
    print(f"\nsystem {system} {variant}: {alarms} ticks alarmed, {quiet} quiet after, "
          f"{cleared} with a fault cleared")
    assert alarms and bool(quiet) == (variant == "unlatched")     # the sequence alarms ...
    assert bool(cleared) == (variant != "nominal" and bool(d.exoneration))   # ... and exonerates


def test_an_ecu_with_the_c_system_keeps_the_pythons_event_memory(libraries):
    """CSystem1 in place of System1 (ecu.Ecu's diagnoser): the same frames out, the same
    DTCs, confirmed at the same ticks."""
    cal, directory = libraries["robust"]
    python = same_event_memory(1, cal, directory, RUNS.ticks("f_em_R"))
    assert [(d["name"], [e["event"] for e in d["events"]]) for d in python] == [
        ("f_em_R", ["set", "confirmed"])], python
