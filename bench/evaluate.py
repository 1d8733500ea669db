"""Evaluate the diagnosis systems (spec 4.5): the jobs of an evaluation plan through the
real frame path, on this machine or a Dask cluster, then report.json, report.md
(bench.report) and figures like the spec's Figures 4.7-4.9. Each run gives one row."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np

from ecu_diag.calibration import load_calibration, residual_units
from ecu_diag.isolation import names
from bench.loop import Trace
from bench.plan import PlanError, check_jobs, expand
from bench.runner import execute, job_calibration
from bench.stats import upper_bound
from plant_sim.scenario import Scenario

# What the spec reports (4.5): detection / isolation after the fault at 400 s
SPEC = {
    1: {"fault_free": "no alarm", "f_em_ki": "isolated in 2 s", "f_em_R": "isolated in 3 s",
        "f_pe": "isolated in 3 s", "f_batt_sc": "isolated in 3 s",
        "f_U_em_sens": "detected < 0.1 s, isolated in 3 s"},
    2: {"fault_free": "no alarm", "f_em_ki": "detected and isolated after about 350 s",
        "f_em_R": "detected in a few s, isolated after about 150 s",
        "f_pe": "detected at once, isolated after about 80 s",
        "f_batt_sc": "detected in a few s, isolated after almost 300 s",
        "f_U_em_sens": "detected fast, isolated after 350 s"},
    3: {"fault_free": "no alarm", "f_em_ki": "detected after > 300 s, not separated from f_w_gb_sens",
        "f_em_R": "detected in a few s, hard to separate from f_w_gb_sens",
        "f_pe": "detected fast, isolated for some time", "f_batt_sc": "isolated in < 100 s",
        "f_U_batt_sens_a": "detected fast, isolated after > 100 s",
        "f_U_batt_sens_b": "isolated in a few s", "f_w_gb_sens": "detected in < 100 s"},
}


def summarize(tr: Trace, sc: Scenario, system: int) -> dict:
    t = tr.tick * tr.dt
    fault = sc.faults[0] if sc.faults else None
    alarm = tr.alarm.any(axis=1)
    t_f = fault.start_s if fault else None
    if fault:
        after = np.flatnonzero(alarm & (t >= t_f - 1e-9))
        detection = float(t[after[0]]) if len(after) else None
        target = 1 << tr.faults.index(fault.name)
        wrong = np.flatnonzero(tr.candidates != target)
        first_ok = wrong[-1] + 1 if len(wrong) else 0
        isolation = float(t[first_ok]) if first_ok < len(t) and t[first_ok] >= t_f - 1e-9 else None
        hit = np.flatnonzero((tr.candidates == target) & (t >= t_f - 1e-9))
        first_isolation = float(t[hit[0]]) if len(hit) else None
        false_alarm = bool(alarm[t < t_f - 1e-9].any())
    else:
        detection = isolation = first_isolation = None
        false_alarm = bool(alarm.any())
    confirmed = [{"dtc": d["name"], "time_s": e["time_s"]} for d in tr.dtcs
                 for e in d["events"] if e["event"] == "confirmed"]
    # a DTC that names a fault other than the one injected sends a mechanic to a good part
    wrong = [c for c in confirmed if c["dtc"] in tr.faults and (not fault or c["dtc"] != fault.name)]
    return {"system": system, "scenario": sc.name, "fault": fault.name if fault else None,
            "seed": sc.seed, "fault_time_s": t_f,
            "fault_magnitude": fault.magnitude if fault else None, "detection_time_s": detection,
            "isolation_time_s": isolation, "first_isolation_time_s": first_isolation,
            "final_candidates": names(int(tr.candidates[-1]), tr.faults),
            "false_alarm": false_alarm,
            "activation": {n: round(float(tr.valid[:, k].mean()), 4)
                           for k, n in enumerate(tr.test_names)},
            "confirmed_dtcs": confirmed, "wrong_dtcs": wrong}


def code_digest() -> str:
    """A digest of everything a run's result depends on besides its job: the source and
    data files of the four packages and the DBC. Rows computed by other code are not
    resumed."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha1()
    for pkg in ("truckbus", "plant_sim", "ecu_diag", "bench", "dbc"):
        for f in sorted((root / pkg).rglob("*")):
            if (f.suffix in (".py", ".toml", ".csv", ".dbc", ".c", ".h")
                    and "__pycache__" not in f.parts):
                h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def evaluate(studies, report_dir: Path, bar=None, workers: int = 2,
             calibration: Path | None = None, scheduler: str | None = None,
             restart: bool = False, core: str = "c", figures: bool = False) -> tuple[list, list]:
    """Run the studies' jobs (resuming from ``report_dir/rows`` unless ``restart``) and
    write report.json, report.md and the figures, with every ECU on ``core``
    (ecu_diag.core.library.CORES; the C's libraries are built for the calibration before
    any run). ``figures``: also draw each scenario's first run (of a study that has
    figures). Returns (rows, failures)."""
    from bench.figures import plot_trace
    from bench.report import write_report
    cal = load_calibration(calibration)           # a bad file fails here, before any run
    digest = hashlib.sha1((json.dumps(cal, sort_keys=True, default=str) + code_digest())
                          .encode()).hexdigest()
    jobs = []
    for st in studies:
        mine = expand(st, digest, core)
        if not mine:
            raise PlanError(f"study {st.name!r}: no runs (no scenario with a fault of its "
                            "systems, or none for its magnitudes)")
        jobs += mine
    for j in jobs:
        j.figure = j.figure and figures
    seen: dict[str, object] = {}
    for j in jobs:
        if j.id in seen:
            raise PlanError(f"study {j.study!r}: {j.scenario.get('name')} seed "
                            f"{j.scenario.get('seed')} ({j.draw or 'as written'}) is planned twice")
        seen[j.id] = j
    check_jobs(jobs)                              # a bad scenario fails before any run
    if core != "python":                          # each calibration's C libraries, once
        from ecu_diag.core import NUMERIC
        from ecu_diag.core.library import core_for
        variants = {}
        for j in jobs:
            c = job_calibration(j, cal)
            variants.setdefault(json.dumps(c, sort_keys=True, default=str), c)
        for c in variants.values():
            core_for(c, NUMERIC[core])
    seeds = calibration_seeds(calibration)
    reserved = set(seeds) & {j.scenario["seed"] for j in jobs}
    if reserved:
        raise PlanError(f"seeds {sorted(reserved)} are the calibration's; evaluate on others")
    if restart and (report_dir / "rows").is_dir():
        shutil.rmtree(report_dir / "rows")
    report_dir.mkdir(parents=True, exist_ok=True)
    # the jobs of this evaluation, in order (rows/ may also hold an earlier plan's)
    (report_dir / "jobs.json").write_text(json.dumps({"jobs": [j.id for j in jobs],
                                                      "calibration_seeds": seeds}) + "\n")

    units = residual_units(calibration)

    def figures(job, traces, rows):
        for system, tr in traces.items():
            row = next(r for r in rows if r["system"] == system)
            plot_trace(tr, report_dir / f"{job.study}_system{system}_{job.scenario['name']}.png",
                       f"System {system}, {job.scenario['name']} (seed {job.scenario['seed']})",
                       row, units[system])

    rows, failures = execute(jobs, report_dir, cal, workers, scheduler, bar, figures)
    (report_dir / "report.json").write_text(json.dumps(rows, indent=1) + "\n")
    (report_dir / "failures.json").write_text(json.dumps(failures, indent=1) + "\n")
    write_report(rows, failures, report_dir, seeds)
    return rows, failures


def calibration_seeds(path: Path | None) -> list[int]:
    """The seeds the calibration's thresholds came from, as ``calibrate`` wrote them into
    the sources of its nu values."""
    import re
    from ecu_diag.calibration import DEFAULT
    text = Path(str(path or DEFAULT)).read_text()
    return sorted({int(x) for m in re.findall(r"seeds ([0-9, ]+)\)", text) for x in m.split(",")})



DELAYS = ("detection_time_s", "first_isolation_time_s", "isolation_time_s")
TABLE_HEADER = ["| scenario | false alarm (95 % upper bound) | detected | median detection delay | "
                "first isolated | median first isolation delay | isolated to the end | median delay | "
                "confirmed DTCs | spec |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]


def scenario_summary(rs: list[dict]) -> dict:
    """All seeds of one (system, scenario): runs, false alarms, and for each of DELAYS the
    number of runs that reached it and the median delay after the fault over all runs
    (bench.report.distribution: None when the runs that never got there decide it)."""
    from bench.report import distribution
    out = {"scenario": rs[0]["scenario"], "fault": rs[0]["fault"], "runs": len(rs),
           "false_alarms": sum(r["false_alarm"] for r in rs),
           "confirmed_dtcs": sorted({c["dtc"] for r in rs for c in r["confirmed_dtcs"]})}
    for key in DELAYS:
        out[key] = distribution(rs, key)[:2] if rs[0]["fault"] else (0, None)
    return out


def system_summaries(rows: list[dict], system: int) -> list[dict]:
    """scenario_summary of each scenario of ``system``, sorted by scenario name."""
    return [scenario_summary([r for r in rows if r["system"] == system and r["scenario"] == scen])
            for scen in sorted({r["scenario"] for r in rows if r["system"] == system})]


def table_row(system: int, s: dict) -> str:
    n = s["runs"]
    if s["fault"]:
        cells = []
        for key in DELAYS:
            count, med = s[key]
            cells += [f"{count}/{n}", f"{med:.2f} s" if med is not None else "never"]
    else:
        cells = ["-"] * 6
    cells.append(", ".join(s["confirmed_dtcs"]) or "none")
    fa = s["false_alarms"]
    fa_cell = f"{fa}/{n} (≤ {100 * upper_bound(fa, n):.0f} %)"
    return (f"| {s['scenario']} | {fa_cell} | " + " | ".join(cells)
            + f" | {SPEC.get(system, {}).get(s['scenario'], '')} |")


def system_table(rows: list[dict], system: int) -> list[str]:
    """The markdown table of one system: a row per scenario."""
    return TABLE_HEADER + [table_row(system, s) for s in system_summaries(rows, system)]


def activation(rows: list[dict], system: int) -> str:
    """Fraction of ticks each test of ``system`` is valid, mean over its runs."""
    act = {}
    for r in rows:
        if r["system"] == system:
            for k, v in r["activation"].items():
                act.setdefault(k, []).append(v)
    return ("Activation (fraction of ticks each test is valid, mean over runs): "
            + ", ".join(f"{k} {np.mean(v):.2f}" for k, v in act.items()))
