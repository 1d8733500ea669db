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
of the Python's (measured, in the comments). The reporting call hands on each tick's outputs once, and an Ecu with
CSystem1 as its diagnoser keeps the Python's event memory. And the shared step alone
(diag_step) equals base.py's on seeded random residuals with the settings of all three
systems, robust (with exoneration), nominal and unlatched."""

from __future__ import annotations

import collections
import copy
import ctypes
import functools
import math
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest

from bench.loop import decoded_ticks
from bench.scenarios import SYSTEM_NOISE
from ecu_diag.calibration import DEFAULT, load_calibration
from ecu_diag.com import Com, Tick
from ecu_diag.ecu import Ecu
from ecu_diag.core.binding import Core, outputs_of
from ecu_diag.isolation import candidates
from ecu_diag.systems import create
from plant_sim.publisher import Publisher
from plant_sim.scenario import build
from truckbus.dbc import load_database

ROOT = Path(__file__).parent.parent
DB = load_database()
CAL = load_calibration()
DT = CAL["com"]["tick_period"]
TIMEOUT = CAL["com"]["timeout_ticks"]
COM_NAMES = Com(DB, TIMEOUT).names
SIGNAL_MESSAGE = {s.name: m.name for m in Com(DB, TIMEOUT).messages for s in m.signals}
FAULTS = {"f_batt_sc": 0.5, "f_em_R": 0.5, "f_U_em_sens": 20.0, "f_pe": 0.5, "f_em_ki": 0.5}
RUNS = ["fault_free", *FAULTS, "timeout"]
# the timeout run: (message, first tick, ticks) of frames not sent
DROPS = [("PLANT_BATTERY", 3600, TIMEOUT + 5), ("PLANT_DRIVER", 4400, TIMEOUT + 9)]
TIMEOUT_TICKS = 6400                    # 80 s of the f_batt_sc run
DOUBLE_RTOL = 1e-9                      # relative, and absolute near zero
KEYS = ("r", "T", "T_over_J", "bound")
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


def _make(*args: str) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    p = subprocess.run(["make", "--no-print-directory", "-s", *args], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr


def _nominal_calibration(path: Path) -> Path:
    """The shipped calibration with System 1 not robust (its spec tests, nu and J)."""
    text = DEFAULT.read_text()
    start, end = text.index("[system1]\n"), text.index("[system1.tests.T1]")
    assert text[start:end].count("robust = true") == 1
    path.write_text(text[:start] + text[start:end].replace("robust = true", "robust = false")
                    + text[end:])
    return path


@pytest.fixture(scope="module")
def libraries(tmp_path_factory) -> dict[str, tuple[dict, Path]]:
    """Each calibration and the directory of its libraries: the shipped one's (make core),
    the nominal one's generated and built in a temporary directory."""
    _make("core")
    tmp = tmp_path_factory.mktemp("nominal")
    cal = _nominal_calibration(tmp / "calibration.toml")
    p = subprocess.run([sys.executable, "-m", "ecu_diag.core.generate", "--calibration", str(cal),
                        "--out", str(tmp / "generated")], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    _make("core", f"CORE_GEN={tmp / 'generated'}", f"CORE_OUT={tmp / 'lib'}")
    return {"robust": (CAL, ROOT / "out" / "core"), "nominal": (load_calibration(cal), tmp / "lib")}


def _scenario(fault: str | None):
    raw = {"cycle": "ftp75", "seed": 1, "duration_s": 120.0 if fault is None else 100.0,
           "noise": SYSTEM_NOISE[1]}
    if fault:
        raw["faults"] = [{"name": fault, "start_s": 40.0, "magnitude": FAULTS[fault]}]
    return build(fault or "fault free", raw)


@functools.cache
def _plant(fault: str | None):
    return decoded_ticks(_scenario(fault))


def _timeout_ticks() -> list[Tick]:
    """The f_batt_sc run's frames as the plant sends them, with DROPS not sent, through
    the Python Com, frame by frame."""
    _, _, run = _plant("f_batt_sc")
    pub = Publisher(DB, run.names, [c[:-len("_sens")] for c in run.names if c.endswith("_sens")])
    com = Com(DB, TIMEOUT)
    ticks = []
    for k in range(TIMEOUT_TICKS):
        missing = {m for m, first, n in DROPS if first <= k < first + n}
        for m, frame in zip(COM_NAMES, pub.frames(k, k * DT, tuple(run.data[k]))):
            if m not in missing:
                ticks += com.receive(frame)
    ticks += com.flush()
    assert com.timeouts == len(DROPS)
    return ticks


@functools.cache
def ticks_of(name: str) -> tuple[Tick, ...]:
    if name == "timeout":
        return tuple(_timeout_ticks())
    return tuple(_plant(None if name == "fault_free" else name)[1])


def _usable(t: Tick) -> frozenset[str]:
    return frozenset(COM_NAMES) - t.timed_out         # as ecu.Ecu.diagnose


def _both(cal: dict, core: Core, name: str):
    """Each tick's Python and C outputs and states (Python after C: the same values)."""
    py, c = create(1, cal, SIGNAL_MESSAGE, DT), core.system1()
    ps, cs = py.init_state(), c.init_state()
    for t in ticks_of(name):
        usable = _usable(t)
        yield t, py.step(ps, t.values, usable), c.step(cs, t.values, usable), ps, cs


def _onsets(outputs: list) -> dict[int, int]:
    """Each test's first alarm tick (alarms latch)."""
    first: dict[int, int] = {}
    for i, o in enumerate(outputs):
        for k, t in enumerate(o.tests):
            if t["alarm"]:
                first.setdefault(k, i)
    return first


def _same_state(ps: dict, cs, where: str) -> None:
    d = cs.diag
    n = len(ps["T"])
    assert list(d.T[:n]) == ps["T"] and list(d.r[:n]) == ps["r"], where
    assert list(d.bound[:n]) == ps["bound"] and list(d.valid[:n]) == ps["valid"], where
    assert d.failed == ps["failed"] and d.gear == ps["gear"], where
    assert (d.gear_cmd if d.has_gear_cmd else None) == ps["gear_cmd"], where
    for key in ("Uf_c", "Uf_s"):
        f = getattr(cs, key)
        assert (f.y if f.initialised else None) == ps[key], f"{where}: {key}"


def test_the_generated_tests_read_what_the_python_tests_read(libraries):
    """Names, fault masks, J and the messages each test needs (generated from the Python
    system's needs) are the Python system's, for both calibrations."""
    for cal, directory in libraries.values():
        py = create(1, cal, SIGNAL_MESSAGE, DT)
        for numeric in ("double", "float"):
            c = Core(numeric, directory).system1()
            assert (c.test_names, c.faults, c.masks, c.all_faults) == (
                py.test_names, py.faults, py.masks, py.all_faults)
            assert c.needs == py.needs and c.robust == py.robust and c.latch == py.latch
            if numeric == "double":
                assert c.J == py.J


@pytest.mark.parametrize("calibration", ["robust", "nominal"])
@pytest.mark.parametrize("run", RUNS)
def test_the_double_build_gives_the_pythons_outputs_and_state(libraries, calibration, run):
    cal, directory = libraries[calibration]
    core = Core("double", directory)
    worst, outputs = 0.0, []
    for t, p, c, ps, cs in _both(cal, core, run):
        where = f"{run} {calibration}, tick {t.tick}"
        assert (c.candidates, c.alarmed, c.gear) == (p.candidates, p.alarmed, p.gear), where
        assert len(c.tests) == len(p.tests), where
        for k, (ct, pt) in enumerate(zip(c.tests, p.tests)):
            assert (ct["valid"], ct["alarm"]) == (pt["valid"], pt["alarm"]), f"{where}, test {k}"
            for key in KEYS:
                d = abs(ct[key] - pt[key])
                worst = max(worst, d / abs(pt[key]) if pt[key] else d)
                assert d <= DOUBLE_RTOL * max(abs(pt[key]), 1.0), (
                    f"{where}, test {k} {key}: C {ct[key]!r}, Python {pt[key]!r}")
        _same_state(ps, cs, where)
        outputs.append(p)
    print(f"\n{run} {calibration} double: largest difference {worst:.3g} relative")
    # what the run is for: the fault isolated at its end, no alarm without one
    py = create(1, cal, SIGNAL_MESSAGE, DT)
    fault = "f_batt_sc" if run == "timeout" else run
    assert outputs[-1].candidates == (0 if run == "fault_free" else 1 << py.faults.index(fault))
    if run == "timeout":                          # a test reading a timed-out message is not valid
        late = [(t, o) for t, o in zip(ticks_of(run), outputs) if t.timed_out]
        assert {m for t, _ in late for m in t.timed_out} == {m for m, _, _ in DROPS}
        assert all(not x["valid"] for t, o in late for x, needs in zip(o.tests, py.needs)
                   if needs & t.timed_out)


@pytest.mark.parametrize("calibration", ["robust", "nominal"])
def test_the_float_build_gives_the_same_decisions(libraries, calibration):
    cal, directory = libraries[calibration]
    core = Core("float", directory)
    names = create(1, cal, SIGNAL_MESSAGE, DT).test_names
    onset_diffs: collections.Counter = collections.Counter()
    tj = [0.0, 0.0]
    dr, db = dict.fromkeys(names, 0.0), dict.fromkeys(names, 0.0)
    for run in RUNS:
        py_out, c_out = [], []
        for t, p, c, _, _ in _both(cal, core, run):
            where = f"{run} {calibration}, tick {t.tick}"
            assert (c.gear, c.candidates) == (p.gear, p.candidates), where
            assert [x["valid"] for x in c.tests] == [x["valid"] for x in p.tests], where
            for name, ct, pt in zip(names, c.tests, p.tests):
                d = abs(ct["T_over_J"] - pt["T_over_J"])
                if pt["T_over_J"] <= 1.0:
                    tj[0] = max(tj[0], d)
                else:
                    tj[1] = max(tj[1], d / pt["T_over_J"])
                dr[name] = max(dr[name], abs(ct["r"] - pt["r"]))
                db[name] = max(db[name], abs(ct["bound"] - pt["bound"]))
            py_out.append(p)
            c_out.append(c)
        assert c_out[-1].candidates == py_out[-1].candidates, run
        po, co = _onsets(py_out), _onsets(c_out)
        assert set(po) == set(co), run
        for k in po:
            onset_diffs[co[k] - po[k]] += 1
            assert abs(co[k] - po[k]) <= ONSET_TICKS, f"{run}: {names[k]} C {co[k]}, Python {po[k]}"
    print(f"\n{calibration} float: alarm onsets C - Python [ticks]: {dict(onset_diffs)}; "
          f"|d(T/J)| {tj[0]:.3g} (T/J <= 1), {tj[1]:.3g} relative beyond; |dr| "
          + ", ".join(f"{n} {v:.3g}" for n, v in dr.items()) + "; |d bound| "
          + ", ".join(f"{n} {v:.3g}" for n, v in db.items()))
    assert tj[0] <= FLOAT_TJ[0] and tj[1] <= FLOAT_TJ[1], tj
    assert all(dr[n] <= FLOAT_R[n] for n in names), dr
    assert all(db[n] <= FLOAT_BOUND[n] for n in names), db


def test_the_report_call_hands_on_each_ticks_outputs_once(libraries):
    cal, directory = libraries["robust"]
    core = Core("double", directory)
    reported = []
    c = core.system1(report=reported.append)
    state = c.init_state()
    ticks = ticks_of("f_em_R")[3150:3300]              # the alarm and its isolation
    returned = [c.step(state, t.values, _usable(t)) for t in ticks]
    assert c.reports == len(ticks) and reported == returned
    assert returned[0].candidates == 0 and returned[-1].candidates


@pytest.mark.parametrize("numeric", ["double", "float"])
def test_the_sampled_gear_rounds_and_holds_as_the_pythons(libraries, numeric):
    """The tick before's command, rounded half to even (Python's round), held to 0..12."""
    core = Core(numeric, libraries["robust"][1])
    py = create(1, CAL, SIGNAL_MESSAGE, DT)
    cs, ps = core.diag_state_t(), py.init_state()
    core.lib.diag_init(ctypes.byref(cs))
    values = [3.0, 0.5, 1.5, 2.5, 2.4999, 11.5, 12.5, 13.0, 40.0, -0.5, -3.0, 7.0, 7.0]
    for v in values:
        c = core.lib.diag_sampled_gear(ctypes.byref(cs), v, py.n_gears)
        assert c == py.sampled_gear(ps, {"gear": v}) and cs.gear_cmd == ps["gear_cmd"], v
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
        self.gear, self.timed_out, self.loud = 0, frozenset(), None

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
        self.timed_out = (frozenset({rng.choice(COM_NAMES)}) if rng.random() < 0.03
                          else frozenset())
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
    def residuals(state, x, usable):
        state["gear"] = feed.gear
        return list(feed.r), list(feed.valid)
    d.residuals = residuals
    d.bounds = lambda state, x: list(feed.bound)
    d.fault_effect = lambda test, fault, size, s, x: feed.effect[(test, fault)]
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
    d = create(system, cal, SIGNAL_MESSAGE, DT)
    feed = _Feed(d, seed=system)
    _python_fed(d, feed)
    ps, cs = d.init_state(), core.diag_state_t()
    core.lib.diag_init(ctypes.byref(cs))
    res, out = core.diag_residuals_t(), core.diag_outputs_t()
    cleared = alarms = quiet = 0
    for i in range(4000):
        feed.tick(i)
        usable = frozenset(COM_NAMES) - feed.timed_out
        p = d.step(ps, {}, usable)
        for j, (k, test, fault, _, _) in enumerate(d.exoneration):
            res.effect[j] = feed.effect[(test, fault)]
        res.r[:feed.n], res.valid[:feed.n], res.bound[:feed.n] = feed.r, feed.valid, feed.bound
        cs.gear = feed.gear
        core.lib.diag_step(ctypes.byref(sc), ctypes.byref(cs), ctypes.byref(res),
                           sum(1 << b for b, m in enumerate(COM_NAMES) if m in usable),
                           ctypes.byref(out))
        assert outputs_of(out) == p, f"system {system} {variant}, tick {i}"
        n = d.n_tests
        assert (list(cs.T[:n]), list(cs.r[:n]), list(cs.bound[:n]), list(cs.valid[:n])) == (
            ps["T"], ps["r"], ps["bound"], ps["valid"]), i
        assert (cs.failed, cs.exonerated) == (ps["failed"], ps["exonerated"]), i
        assert list(cs.shadow[:len(d.exoneration)]) == ps["shadow"], i
        quiet += alarms > 0 and p.alarmed == 0          # after an alarm, none
        alarms += p.alarmed != 0
        cleared += p.candidates != candidates(p.alarmed, d.masks, d.all_faults)
    print(f"\nsystem {system} {variant}: {alarms} ticks alarmed, {quiet} quiet after, "
          f"{cleared} with a fault cleared")
    assert alarms and bool(quiet) == (variant == "unlatched")     # the sequence alarms ...
    assert bool(cleared) == (variant != "nominal" and bool(d.exoneration))   # ... and exonerates


def test_an_ecu_with_the_c_system_keeps_the_pythons_event_memory(libraries):
    """CSystem1 in place of System1 (ecu.Ecu's diagnoser): the same DTCs, confirmed at the
    same ticks."""
    cal, directory = libraries["robust"]
    ecus = [Ecu(DB, cal, 1), Ecu(DB, cal, 1, diagnoser=Core("double", directory).system1())]
    for t in ticks_of("f_em_R"):
        assert ecus[0].diagnose(t) == ecus[1].diagnose(t), t.tick
    python, c = (e.dem.summary(DT) for e in ecus)
    assert c == python, c
    assert [(d["name"], [e["event"] for e in d["events"]]) for d in python] == [
        ("f_em_R", ["set", "confirmed"])], python
