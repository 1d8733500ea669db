"""A run's row of the evaluation (``summarize``: its detection, isolation and DTC times
from its trace), and what the rows of many runs add up to: the delay distributions and
each system's table against what the spec reports (4.5)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ecu_diag.isolation import names
from bench.stats import upper_bound

if TYPE_CHECKING:
    from bench.loop import Trace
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


def delays(rows: list[dict], key: str) -> list[float]:
    """Delays after the fault of the rows that reached ``key`` (detection or isolation)."""
    return sorted(r[key] - r["fault_time_s"] for r in rows if r[key] is not None)


def _rank(d: list[float], q: float) -> float:
    """The nearest-rank q-quantile of sorted ``d`` (no interpolation: inf stays inf)."""
    return d[max(0, math.ceil(q * len(d)) - 1)]


def distribution(rows: list[dict], key: str) -> tuple[int, float | None, float | None, float | None]:
    """(runs that reached ``key``, median, 90th percentile, worst) of the delay over all
    runs, a run that never got there counting as an infinite delay (None: inf)."""
    d = delays(rows, key)
    full = d + [math.inf] * (len(rows) - len(d))
    if not full:
        return 0, None, None, None
    out = [_rank(full, 0.5), _rank(full, 0.9), full[-1]]
    return len(d), *(None if math.isinf(x) else x for x in out)


DELAYS = ("detection_time_s", "first_isolation_time_s", "isolation_time_s")
TABLE_HEADER = ["| scenario | false alarm (95 % upper bound) | detected | median detection delay | "
                "first isolated | median first isolation delay | isolated to the end | median delay | "
                "confirmed DTCs | spec |",
                "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]


def scenario_summary(rs: list[dict]) -> dict:
    """All seeds of one (system, scenario): runs, false alarms, and for each of DELAYS the
    number of runs that reached it and the median delay after the fault over all runs
    (distribution: None when the runs that never got there decide it)."""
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
