"""The evaluation's batch path (a run's records through the C core's Com, a system's step
and its event reports in one call, ecu_diag.core.run; the event memory replayed from the
reports, Ecu.replay_reports; bench.loop.run_batch) against the per-tick path it stands
for: the double build against the Python reference, the float build against its own
per-tick path, on every scenarios/paper run, on runs with bad frames and gaps, with the
robust and the nominal calibration and with the road on board, on all three systems."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.summary import summarize
from bench.loop import _publisher, _Recorder, _seen, batch_trace, run_batch, run_cores
from bench.plan import SYSTEM_FAULTS
from bench.runner import job_calibration
from bench.scenarios import SYSTEM_NOISE
from corelib import ROAD, ROAD_BIAS, road_calibration
from ecu_diag.calibration import load_calibration
from ecu_diag.com import Com
from ecu_diag.core import NUMERIC
from ecu_diag.core.frames import RECORD
from ecu_diag.core.library import core_for, diagnoser
from ecu_diag.core.library import com as core_com
from ecu_diag.core.run import records, report_runs, run_records
from ecu_diag.ecu import Ecu
from plant_sim.scenario import build
from plant_sim.simulator import Simulator
from truckbus.dbc import load_database

ROOT = Path(__file__).parent.parent
DB = load_database()
CAL = load_calibration()
NOISE = {s: SYSTEM_NOISE[s] for s in (1, 2, 3)}
FIELDS = ("tick", "r", "bound", "T", "valid", "alarm", "candidates", "gear")
REFERENCE = {"c": "python", "c-float": "c-float"}     # each build's per-tick reference


def same_trace(got, want, where: str) -> None:
    for f in FIELDS:
        a, b = getattr(got, f), getattr(want, f)
        assert a is not None and np.array_equal(a, b), f"{where}: {f} differs"
    assert got.dtcs == want.dtcs, where
    assert got.health == want.health, where


def _paper(path: Path, seconds: float) -> tuple:
    raw = tomllib.loads(path.read_text())
    raw = {**raw, "duration_s": seconds, "noise": SYSTEM_NOISE[2]}
    fault = raw["faults"][0]["name"] if raw.get("faults") else None
    systems = [s for s in (1, 2, 3) if fault is None or fault in SYSTEM_FAULTS[s]]
    return build(path.stem, raw), systems


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted((ROOT / "scenarios" / "paper").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_batch_path_gives_the_per_tick_traces_and_rows_on_every_paper_scenario(path):
    """460 s of each (the faults come at 400 s): every tick's residuals, bounds, CUSUMs,
    validity, alarms, candidates and gear, the DTCs' events and the health counters, and
    so the rows. The double build against the Python on the same decoded ticks; the float
    build, whose Com decodes in float, against its own Com and system frame by frame."""
    sc, systems = _paper(path, 460.0)
    ref = run_cores(sc, systems, CAL, NOISE, ("python",))["python"]
    got = run_batch(sc, systems, CAL, NOISE, "c", traces=True)
    for s in systems:
        same_trace(got[s], ref[s], f"{path.stem}, system {s}, c")
        assert summarize(got[s], sc, s) == summarize(ref[s], sc, s)
    for seen, group, _ in _seen(sc, systems, NOISE):
        recs = records(_publisher(DB, seen).frame_arrays(seen.data))
        for s in group:
            ecu_r, want = _per_tick(_frames(recs), s, CAL, "c-float")
            ecu_b, got_f = _batch(recs, s, CAL, "c-float")
            same_trace(got_f, want, f"{path.stem}, system {s}, c-float")
            assert ecu_b.dem.stored() == ecu_r.dem.stored()
            assert summarize(got_f, sc, s) == summarize(want, sc, s)


@pytest.mark.slow
def test_batch_path_equals_the_per_tick_path_with_the_nominal_calibration():
    """The spec's tests (robust = false), through a library built for that calibration."""
    nominal = {**CAL, **{f"system{s}": {**CAL[f"system{s}"], "robust": False} for s in (1, 2, 3)}}
    sc, systems = _paper(ROOT / "scenarios" / "paper" / "f_pe.toml", 440.0)
    ref = run_cores(sc, systems, nominal, NOISE, ("python",))["python"]
    got = run_batch(sc, systems, nominal, NOISE, "c", traces=True)
    for s in systems:
        same_trace(got[s], ref[s], f"nominal, system {s}")
        assert got[s].J == ref[s].J and not any(got[s].bound.ravel())


@pytest.mark.slow
def test_batch_path_equals_the_per_tick_path_with_the_road_on_board():
    """Systems 2 and 3 with the road on board (corelib's road calibrations, both in one),
    300 s of FTP75 over a graded road with the road sensors biased and f_a_x_sens from
    180 s: the double build's traces, DTCs and rows the Python's, the float build's its own
    per-tick path's (Com and system frame by frame), the event memory included."""
    cal = road_calibration(2)
    cal["system3"] = road_calibration(3)["system3"]
    sc = build("road", {"cycle": "ftp75", "seed": 1, "duration_s": 300.0, "road": ROAD,
                        "sensor_bias": ROAD_BIAS, "noise": SYSTEM_NOISE[2],
                        "faults": [{"name": "f_a_x_sens", "start_s": 180.0, "magnitude": 0.5}]})
    systems = [2, 3]
    ref = run_cores(sc, systems, cal, NOISE, ("python",))["python"]
    got = run_batch(sc, systems, cal, NOISE, "c", traces=True)
    for s in systems:
        same_trace(got[s], ref[s], f"road, system {s}, c")
        assert summarize(got[s], sc, s) == summarize(ref[s], sc, s)
        assert got[s].J == ref[s].J and {d["name"] for d in got[s].dtcs} == {"f_a_x_sens"}
        assert "T6" in got[s].test_names or "T8" in got[s].test_names
    for seen, group, _ in _seen(sc, systems, NOISE):
        recs = records(_publisher(DB, seen).frame_arrays(seen.data))
        for s in group:
            ecu_r, want = _per_tick(_frames(recs), s, cal, "c-float")
            ecu_b, got_f = _batch(recs, s, cal, "c-float")
            same_trace(got_f, want, f"road, system {s}, c-float")
            assert ecu_b.dem.stored() == ecu_r.dem.stored()


def test_batch_path_without_traces_keeps_only_what_rows_need():
    sc = build("short", {"cycle": "ftp75", "seed": 4, "duration_s": 30.0})
    with_traces = run_batch(sc, [1], CAL, None, "c", traces=True)[1]
    rows_only = run_batch(sc, [1], CAL, None, "c")[1]
    assert rows_only.r is None and rows_only.T is None and rows_only.bound is None
    assert summarize(rows_only, sc, 1) == summarize(with_traces, sc, 1)


# -- bad frames and gaps ----------------------------------------------------------------

def _frames(recs: np.ndarray) -> list:
    """python-can messages of records, as a bus would hand them on."""
    import can
    out = []
    for ident, length, flags, data in RECORD.iter_unpack(recs.tobytes()):
        out.append(can.Message(arbitration_id=ident, is_extended_id=bool(flags & 1),
                               is_error_frame=bool(flags & 4), data=data[:min(length, 8)]))
    return out


def _per_tick(frames: list, system: int, cal: dict, core: str):
    """The per-tick path over received frames: Com frame by frame, then Ecu.diagnose."""
    if core == "python":
        com, system_ = Com(DB, cal["com"]["timeout_ticks"]), None
    else:
        com, system_ = core_com(cal, core), diagnoser(system, cal, core)
    ecu = Ecu(DB, cal, system, com=com, diagnoser=system_)
    rec = _Recorder(ecu)
    for t in com.receive_frames(frames) + com.flush():
        ecu.diagnose(t)
    return ecu, rec.trace(ecu)


def _batch(recs: np.ndarray, system: int, cal: dict, core: str):
    lib = core_for(cal, NUMERIC[core])
    run = run_records(lib, system, recs, traces=True)
    ecu = Ecu(DB, cal, system, com=run.com, diagnoser=getattr(lib, f"system{system}")())
    ecu.replay_reports(run)
    return ecu, batch_trace(ecu, run)


@pytest.fixture(scope="module")
def damaged() -> np.ndarray:
    """60 s of FTP75 with a battery short circuit at 20 s, its frames damaged: CRCs and
    alive counters broken, frames of unknown ids, of other lengths, error frames, a
    message missing for longer than the timeout, single frames of a tick, and gaps of
    whole ticks (outages)."""
    sc = build("damaged", {"cycle": "ftp75", "seed": 7, "duration_s": 60.0,
                           "faults": [{"name": "f_batt_sc", "start_s": 20.0, "magnitude": 0.5}]})
    run = Simulator(sc).run()
    recs = records(_publisher(DB, run).frame_arrays(run.data)).copy()
    n_msg = len(Com(DB, 1).names)
    per_tick = recs.reshape(-1, n_msg, RECORD.size)
    rng = np.random.default_rng(5)
    bad = rng.random(len(recs)) < 0.004
    recs[bad, 8 + rng.integers(0, 8, bad.sum())] ^= 0x5A            # CRC or a value
    keep = np.ones(len(recs), bool)
    ticks = len(per_tick)
    keep.reshape(ticks, n_msg)[1000:1012, 3] = False                 # a message times out
    keep.reshape(ticks, n_msg)[2400:2460, :] = False                 # an outage
    keep.reshape(ticks, n_msg)[3000:3400, 1:] = False                # a tick a frame
    keep.reshape(ticks, n_msg)[4000:4003, :] = False                 # a gap within the timeout
    body = recs[keep]
    junk = np.zeros((40, RECORD.size), np.uint8)
    junk[:, 0:4] = np.frombuffer((0x18FF0001).to_bytes(4, "little"), np.uint8)
    junk[:, 4], junk[:, 5] = 8, 1                                    # an unknown id
    junk[20:30, 0:4] = recs[0, 0:4]
    junk[20:30, 4] = 5                                               # a plant id, 5 bytes
    junk[30:, 5] = 1 | 4                                             # error frames
    at = len(body) // 2
    return np.concatenate([junk[:20], body[:at], junk[20:], body[at:]])


@pytest.mark.slow
@pytest.mark.parametrize("core", ["c", "c-float"])
@pytest.mark.parametrize("system", [1, 2, 3])
def test_batch_path_equals_the_per_tick_path_on_bad_frames_and_gaps(damaged, system, core):
    ecu_r, want = _per_tick(_frames(damaged), system, CAL, REFERENCE[core])
    ecu_b, got = _batch(damaged, system, CAL, core)
    same_trace(got, want, f"system {system}, {core}")
    health = got.health
    assert health["bad_crc"] and health["bad_counter"] and health["unknown_id"]
    assert health["bad_dlc"] and health["timeouts"] >= 2 and health["outages"] >= 1
    assert any(d["name"] == "lost_communication_plant" for d in got.dtcs)
    assert ecu_b.dem.stored() == ecu_r.dem.stored()          # freeze frames too
    assert ecu_b.report()["ticks"] == ecu_r.report()["ticks"] == len(got.tick)


# -- the event memory from the reports ------------------------------------------------

@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(st.data())
def test_replayed_reports_give_the_memory_of_reporting_every_tick(data):
    """Any report sequence, with debounce over several ticks, confirmation times and a
    memory small enough to displace entries: the memory (status bits, counters, freeze
    frames, events) of Ecu.replay_reports is that of handing every tick's reports on."""
    cal = copy.deepcopy(CAL)
    cal["dem"] = {**cal["dem"], "memory_size": data.draw(st.integers(1, 4), "memory"),
                  "debounce_failed_ticks": data.draw(st.integers(1, 4), "up"),
                  "debounce_passed_ticks": data.draw(st.integers(1, 4), "down")}
    for d in cal["dtc"].values():
        d["confirm_ticks"] = data.draw(st.integers(0, 12), "confirm")
    n = data.draw(st.integers(1, 240), "ticks")
    events = 1 + len(cal["system3"]["faults"])
    failed, passed = np.zeros(n, np.int64), np.zeros(n, np.int64)
    for e in range(events):                  # each event: runs of a kind, 1 to 30 ticks long
        i = 0
        while i < n:
            kind, length = data.draw(st.sampled_from((1, -1, 0))), data.draw(st.integers(1, 30))
            (failed if kind > 0 else passed)[i:i + length] |= (1 << e) if kind else 0
            i += length
    tick = np.cumsum([1 + data.draw(st.integers(0, 3)) * (i % 7 == 3) for i in range(n)])
    outage = np.array([t - 2 if data.draw(st.integers(0, 20)) == 0 else -1 for t in tick])
    failed, passed = failed.tolist(), passed.tolist()

    class Reports:
        def values(self, i):
            return {"SoC_est": 0.5 + i, "U_batt_a": 600.0, "I_batt": float(i), "w_gb": 1.0,
                    "T_em": 2.0, "w_w": 3.0, "gear": 4.0}
    run = Reports()
    run.tick, run.failed, run.passed, run.outage_from = tick, np.array(failed), np.array(passed), outage
    run.runs = report_runs(run.failed, run.passed, outage, events)
    every, replayed = Ecu(DB, cal, 3), Ecu(DB, cal, 3)
    every.first_tick = int(tick[0])
    for i in range(n):
        every.last_tick, every._values = int(tick[i]), run.values(i)
        every._report(int(tick[i]), failed[i], passed[i], int(outage[i]) if outage[i] >= 0 else None)
    replayed.replay_reports(run)
    assert replayed.dem.stored() == every.dem.stored()
    assert replayed.dem.summary(0.0125) == every.dem.summary(0.0125)
    assert [(d.fdc, d.failing_since) for d in replayed.dem.dtcs.values()] == \
           [(d.fdc, d.failing_since) for d in every.dem.dtcs.values()]


@pytest.mark.slow
def test_a_nominal_job_runs_on_a_library_of_its_own_calibration():
    """job_calibration's nominal diagnosis reaches the C: its J are the spec's tests'."""
    from bench.plan import Job
    from ecu_diag.systems import create
    job = Job("s", [2], {"name": "x", "cycle": "ftp75", "seed": 1}, str(ROOT), diagnosis="nominal")
    nominal = job_calibration(job, CAL)
    c, py = core_for(nominal, "double").system2(), create(2, nominal, Com(DB, 1).signal_bit, 0.0125)
    assert not c.robust and c.J == py.J
    assert c.J != core_for(CAL, "double").system2().J
