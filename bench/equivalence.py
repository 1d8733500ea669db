"""The C core against the Python reference on whole runs (docs/core.md, Equivalence):
every scenario of scenarios/paper on seeds 1-3 (on each system that has its fault) and
fault-free FTP75 on seeds 1-10 (on all three), each system on the Python, the C double
build and the C float32 build, on the same decoded ticks (bench.loop.run_cores), with each
system's evaluation noise.

For each run and system, a row:

- double against Python: the largest difference of r, T, T/J and bound over every test
  and tick, relative to max(|Python's|, 1) (``double_max_rel``); whether valid flags,
  alarms and candidates are the same on every tick (``double_same_ticks``) and the DTCs
  the same, with their event ticks (``double_same_dtcs``);
- float32 against Python: the same DTCs and final candidates; each test's first alarm,
  C tick less Python tick (``float_onsets``; a test that alarms on one side only is
  ``float_onset_missing``); the detection and isolation times' difference in ticks; the
  ticks whose candidates differ; the largest |d(T/J)| while T/J <= 1 and beyond (with its
  test and T/J).

    truck-bench equivalence --report out/equivalence [--workers 2]

writes rows/ (resumed as an evaluation's), report.json and prints the summary; `truck-bench
docs --equivalence out/equivalence/report.json` puts its table in docs/core.md.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from bench.loop import Trace, run_cores
from bench.plan import Study, expand
from bench.runner import execute, job_calibration
from ecu_diag.core import CORES

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "scenarios" / "paper"


def studies() -> list[Study]:
    faults = sorted(p for p in PAPER.glob("*.toml") if p.name != "fault_free.toml")
    return [Study("equivalence_paper", [1, 2, 3], faults, [1, 2, 3], figures=False),
            Study("equivalence_fault_free", [1, 2, 3], [PAPER / "fault_free.toml"],
                  list(range(1, 11)), figures=False)]


def _onsets(alarm: np.ndarray) -> list[int | None]:
    return [int(np.argmax(alarm[:, k])) if alarm[:, k].any() else None
            for k in range(alarm.shape[1])]


def _first(mask: np.ndarray) -> int | None:
    return int(np.argmax(mask)) if mask.any() else None


def _detection_and_isolation(py: Trace, f: Trace, fault: str | None, t_fault: float | None) -> dict:
    """The float build's first alarm and first isolation after the fault, less the
    Python's [ticks]; None without a fault or where either side has none."""
    out = {"float_detection_ticks": None, "float_isolation_ticks": None}
    if fault is None:
        return out
    after = py.tick * py.dt >= t_fault - 1e-9
    target = 1 << py.faults.index(fault)
    for key, of in (("float_detection_ticks", lambda tr: tr.alarm.any(axis=1)),
                    ("float_isolation_ticks", lambda tr: tr.candidates == target)):
        a, b = _first(of(py) & after), _first(of(f) & after)
        if a is not None and b is not None:
            out[key] = b - a
    return out


def compare(py: Trace, c: Trace, f: Trace, fault: str | None, t_fault: float | None) -> dict:
    J = np.asarray(py.J, dtype=float)
    worst = 0.0
    for a, b in ((py.r, c.r), (py.T, c.T), (py.T / J, c.T / J), (py.bound, c.bound)):
        worst = max(worst, float(np.max(np.abs(b - a) / np.maximum(np.abs(a), 1.0))))
    same_ticks = bool((py.valid == c.valid).all() and (py.alarm == c.alarm).all()
                      and (py.candidates == c.candidates).all())
    tj_p, tj_f = py.T / J, f.T / J
    d = np.abs(tj_f - tj_p)
    small = tj_p <= 1.0
    k = np.unravel_index(int(np.argmax(d)), d.shape)
    onsets = []
    missing = 0
    for a, b in zip(_onsets(py.alarm), _onsets(f.alarm)):
        if (a is None) != (b is None):
            missing += 1
        elif a is not None:
            onsets.append(b - a)
    return {"ticks": len(py.tick), "double_max_rel": worst, "double_same_ticks": same_ticks,
            "double_same_dtcs": py.dtcs == c.dtcs, "float_same_dtcs": py.dtcs == f.dtcs,
            "float_same_final": int(py.candidates[-1]) == int(f.candidates[-1]),
            "float_onsets": onsets, "float_onset_missing": missing,
            **_detection_and_isolation(py, f, fault, t_fault),
            "float_candidate_ticks": int((py.candidates != f.candidates).sum()),
            "float_max_dTJ_small": float(d[small].max()) if small.any() else 0.0,
            "float_max_dTJ_rel_beyond": float((d[~small] / tj_p[~small]).max()) if (~small).any() else 0.0,
            "float_max_dTJ": [float(d[k]), py.test_names[k[1]], float(tj_p[k])]}


def compare_job(job, calibration: dict) -> dict:
    """bench.runner's run for one job: every system of it on the three cores."""
    sc = job.build()
    cal = job_calibration(job, calibration)
    traces = run_cores(sc, job.systems, cal, job.noise_of, CORES)
    fault = sc.faults[0] if sc.faults else None
    rows = [{"study": job.study, "job": job.id, "system": s, "scenario": sc.name,
             "seed": sc.seed, **compare(traces["python"][s], traces["c"][s], traces["c-float"][s],
                                        fault.name if fault else None,
                                        fault.start_s if fault else None)} for s in job.systems]
    return {"rows": rows, "traces": {}}


def summary(rows: list[dict]) -> list[dict]:
    """One line per system over its rows."""
    out = []
    for s in sorted({r["system"] for r in rows}):
        mine = [r for r in rows if r["system"] == s]
        onsets = [x for r in mine for x in r["float_onsets"]]
        iso = [r["float_isolation_ticks"] for r in mine if r["float_isolation_ticks"] is not None]
        big = max((r["float_max_dTJ"] for r in mine), key=lambda x: x[0])
        out.append({
            "system": s, "runs": len(mine), "ticks": sum(r["ticks"] for r in mine),
            "double_max_rel": max(r["double_max_rel"] for r in mine),
            "double_same": sum(r["double_same_ticks"] and r["double_same_dtcs"] for r in mine),
            "float_same_dtcs": sum(r["float_same_dtcs"] for r in mine),
            "float_same_final": sum(r["float_same_final"] for r in mine),
            "onsets": len(onsets), "onset_diffs": {str(v): onsets.count(v) for v in sorted(set(onsets))},
            "onset_missing": sum(r["float_onset_missing"] for r in mine),
            "isolation_diffs": {str(v): iso.count(v) for v in sorted(set(iso))},
            "candidate_ticks": sum(r["float_candidate_ticks"] for r in mine),
            "max_dTJ_small": max(r["float_max_dTJ_small"] for r in mine),
            "max_dTJ_rel_beyond": max(r["float_max_dTJ_rel_beyond"] for r in mine),
            "max_dTJ": big})
    return out


def run(report_dir: Path, workers: int = 2, bar=None,
        calibration: Path | None = None) -> tuple[list[dict], list[dict]]:
    """Run (or resume) every job into report_dir; (the summary, the failures)."""
    from bench.evaluate import code_digest
    from ecu_diag.calibration import load_calibration
    from ecu_diag.core.library import core_for
    cal = load_calibration(calibration)
    core_for(cal, "double")              # built before any worker needs them
    core_for(cal, "float")
    digest = hashlib.sha1((json.dumps(cal, sort_keys=True, default=str) + code_digest()
                           + "equivalence").encode()).hexdigest()
    jobs = [j for st in studies() for j in expand(st, digest)]
    report_dir.mkdir(parents=True, exist_ok=True)
    (report_dir / "jobs.json").write_text(json.dumps({"jobs": [j.id for j in jobs]}) + "\n")
    rows, failures = execute(jobs, report_dir, cal, workers, bar=bar, run=compare_job)
    (report_dir / "report.json").write_text(json.dumps({"summary": summary(rows), "rows": rows},
                                                       indent=1) + "\n")
    return summary(rows), failures
