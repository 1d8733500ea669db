"""Evaluate diagnosis systems on the paper's scenarios (spec 4.5): every (system,
scenario, seed) as a closed loop through the real frame path, in parallel, then
report.json, report.md and figures like the spec's Figures 4.7-4.9."""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from ecu_diag.calibration import load_calibration
from ecu_diag.isolation import names
from bench.loop import Trace, run_loop
from bench.scenarios import SYSTEM_NOISE
from bench.stats import upper_bound
from plant_sim.scenario import Scenario, load_scenario

EVALUATION_SEEDS = tuple(range(1, 11))
SYSTEM_FAULTS = {1: ["f_em_ki", "f_em_R", "f_pe", "f_batt_sc", "f_U_em_sens"],
                 2: ["f_em_ki", "f_em_R", "f_pe", "f_batt_sc", "f_U_em_sens"],
                 3: ["f_em_ki", "f_em_R", "f_pe", "f_batt_sc", "f_U_batt_sens_a",
                     "f_U_batt_sens_b", "f_w_gb_sens"]}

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


def scenario_files(paths) -> list[Path]:
    """Scenario files from folders (every *.toml in them) and files."""
    out = []
    for p in map(Path, paths):
        out += sorted(p.glob("*.toml")) if p.is_dir() else [p]
    return out


def jobs(systems, scenarios, seeds) -> list[tuple[int, Path, int]]:
    out = []
    for system in systems:
        for path in scenario_files(scenarios):
            sc = load_scenario(path)
            fault = sc.faults[0].name if sc.faults else None
            if fault is None or fault in SYSTEM_FAULTS[system]:
                out += [(system, path, seed) for seed in seeds]
    return out


def _scenario(path: Path, system: int, seed: int, vehicle: dict | None = None) -> Scenario:
    sc = load_scenario(path)
    noise = {**SYSTEM_NOISE[system], **sc.noise}
    merged = {k: dict(v) for k, v in sc.vehicle.items()}
    for section, entries in (vehicle or {}).items():
        merged.setdefault(section, {}).update(entries)
    sc = replace(sc, seed=seed, noise=noise, vehicle=merged)
    sc.parameters()                  # refuse a bad override before running
    return sc


def run_job(job) -> dict:
    system, path, seed, vehicle, calibration = job
    sc = _scenario(path, system, seed, vehicle)
    tr = run_loop(sc, system, load_calibration(calibration))
    return {"row": summarize(tr, sc, system), "trace": tr}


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
    return {"system": system, "scenario": sc.name, "fault": fault.name if fault else None,
            "seed": sc.seed, "fault_time_s": t_f, "detection_time_s": detection,
            "isolation_time_s": isolation, "first_isolation_time_s": first_isolation,
            "final_candidates": names(int(tr.candidates[-1]), tr.faults),
            "false_alarm": false_alarm,
            "activation": {n: round(float(tr.valid[:, k].mean()), 4)
                           for k, n in enumerate(tr.test_names)},
            "confirmed_dtcs": confirmed}


def evaluate(systems, scenarios, seeds, report_dir: Path, progress=None,
             workers: int = 2, vehicle: dict | None = None,
             calibration: Path | None = None) -> list[dict]:
    """``vehicle``: parameter overrides for every run, {section: {name: value}};
    ``calibration``: the ECU's calibration file (default: the shipped one)."""
    load_calibration(calibration)                 # a bad file fails here, before any run
    report_dir.mkdir(parents=True, exist_ok=True)
    todo = [(*job, vehicle, calibration) for job in jobs(systems, scenarios, seeds)]
    rows, figures = [], {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for i, res in enumerate(pool.map(run_job, todo)):
            row = res["row"]
            rows.append(row)
            key = (row["system"], row["scenario"])
            if key not in figures:                    # one figure per scenario: first seed
                figures[key] = res["trace"]
            if progress:
                progress(i + 1, len(todo))
    (report_dir / "report.json").write_text(json.dumps(rows, indent=1) + "\n")
    from bench.figures import plot_trace
    for (system, scenario), tr in figures.items():
        plot_trace(tr, report_dir / f"system{system}_{scenario}.png",
                   f"System {system}, {scenario}")
    (report_dir / "report.md").write_text(markdown(rows, sorted(figures)))
    return rows


def _median(xs):
    xs = [x for x in xs if x is not None]
    return float(np.median(xs)) if xs else None


DELAYS = ("detection_time_s", "first_isolation_time_s", "isolation_time_s")
TABLE_HEADER = ["| scenario | false alarm (95 % upper bound) | detected | median detection delay | "
                "first isolated | median first isolation delay | isolated to the end | median delay | "
                "confirmed DTCs | spec |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]


def scenario_summary(rs: list[dict]) -> dict:
    """All seeds of one (system, scenario): runs, false alarms, and for each of DELAYS the
    number of runs that reached it and the median delay after the fault (None: none did)."""
    out = {"scenario": rs[0]["scenario"], "fault": rs[0]["fault"], "runs": len(rs),
           "false_alarms": sum(r["false_alarm"] for r in rs),
           "confirmed_dtcs": sorted({c["dtc"] for r in rs for c in r["confirmed_dtcs"]})}
    for key in DELAYS:
        d = [r[key] - r["fault_time_s"] if r[key] is not None else None for r in rs]
        out[key] = (sum(x is not None for x in d), _median(d))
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
            cells += [f"{count}/{n}", f"{med:.2f} s" if med is not None else "-"]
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


def markdown(rows: list[dict], figures) -> str:
    out = ["# Evaluation of the diagnosis systems", "",
           "Each row: all seeds of one scenario. Delays are from the fault at 400 s. 'First "
           "isolated': the candidate set is exactly the true fault for the first time; 'isolated "
           "to the end': it is so from then to the end of the cycle. Confirmed DTCs: every DTC "
           "the ECU confirmed in any seed's run. False alarm: runs with one, and the one-sided "
           "95 % Clopper-Pearson upper bound of the false-alarm rate.", ""]
    for system in sorted({r["system"] for r in rows}):
        out += [f"## System {system}", ""] + system_table(rows, system)
        out += ["", activation(rows, system), ""]
        for s, scen in figures:
            if s == system:
                out.append(f"![System {system}, {scen}](system{system}_{scen}.png)")
        out.append("")
    return "\n".join(out) + "\n"
