"""truck-bench docs: the result tables of README.md and docs/*.md, generated from the
committed inputs in docs/results/.

- ``docs/results/evaluation.json``: the rows of an ``ecu-diag evaluate`` report.json of
  ``plans/statistics.toml`` (a row per run, bench.summary.summarize, without the
  scenario tables, which each row's draw states); the tables are bench.evaluate's and
  bench.report's own.
- ``docs/results/robustness.json``: the same, of ``plans/robustness.toml`` (robust and
  nominal diagnosis side by side, docs/robustness.md).
- ``docs/results/benchmarks.json``: the figures of ``make bench`` (each benchmark's
  ``--json FILE``, collected from one folder) and the machine they were measured on.

A generated block is everything between ``<!-- generated: NAME -->`` and
``<!-- end generated -->``; the rest of a page is written by hand and left alone.
"""

from __future__ import annotations

import json
import os
import platform
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent          # the checkout this bench is in
EVALUATION = Path("docs/results/evaluation.json")
ROBUSTNESS = Path("docs/results/robustness.json")
FIRMWARE = Path("docs/results/firmware.json")       # benchmarks/bench_firmware.py's record
EQUIVALENCE = Path("docs/results/equivalence.json")  # truck-bench equivalence's summary
BENCHMARKS = Path("docs/results/benchmarks.json")
CONCEPTS = Path("docs/results/concepts.json")        # ecu-diag structure --concepts --json
VEHICLES = Path("docs/results/vehicles.json")        # benchmarks/bench_vehicles.py --json
ROAD = Path("docs/results/road_structure.json")      # ecu-diag structure --road-analysis --json
ROAD_RESULTS = Path("docs/results/road.json")        # ecu-diag evaluate --plan plans/road.toml
BLOCK = re.compile(r"(<!-- generated: ([\w-]+) -->\n)(.*?)(<!-- end generated -->)", re.S)
ROW_KEYS = ("study", "system", "scenario", "fault", "seed", "fault_time_s", "detection_time_s",
            "first_isolation_time_s", "isolation_time_s", "false_alarm", "activation",
            "confirmed_dtcs", "wrong_dtcs", "draw")
# the studies of plans/statistics.toml the per-system tables and the headline come from
FAULT_FREE, DELAYS = "fault_free_ftp75", "delays"
FAULT_FREE_ROBUST = "fault_free_ftp75_robust"     # the diagnosis as shipped, at scale
BENCHMARK_KINDS = ("plant", "ecu", "loop", "loop_realtime", "hub", "view", "complexity",
                   "evaluate", "dask")


# -- what the benchmarks write ----------------------------------------------------------

def machine() -> dict:
    """CPU model (from /proc/cpuinfo where there is one), cores, Python version."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version()}


def write_figures(path: Path | None, benchmark: str, figures: dict) -> None:
    """A benchmark's ``--json FILE``: the figures it prints, with the machine."""
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {"benchmark": benchmark, "machine": machine(), **figures}
    path.write_text(json.dumps(record, indent=1) + "\n")


# -- inputs ------------------------------------------------------------------------------

def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None


def check_rows(rows, path: Path) -> list[dict]:
    """The applicable rows of a report.json, each checked to have the keys tables need."""
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ValueError(f"{path}: expected the list of rows of an ecu-diag evaluate report.json")
    for i, r in enumerate(rows):
        missing = [k for k in ROW_KEYS if k not in r]
        if missing and r.get("applicable", True):
            raise ValueError(f"{path}: row {i} has no {', '.join(missing)}")
    return [r for r in rows if r.get("applicable", True)]


def collect_benchmarks(folder: Path) -> dict:
    """The ``--json`` files of one ``make bench`` in ``folder`` -> benchmarks.json."""
    out: dict = {}
    machines = set()
    for path in sorted(folder.glob("*.json")):
        rec = _read_json(path)
        kind = rec.get("benchmark") if isinstance(rec, dict) else None
        if kind in ("firmware", "vehicles"):    # their own files: truck-bench docs --firmware, --vehicles
            continue
        if kind not in BENCHMARK_KINDS:
            raise ValueError(f"{path}: not a benchmark record (key 'benchmark' one of "
                             f"{', '.join(BENCHMARK_KINDS)})")
        machines.add(json.dumps(rec["machine"], sort_keys=True))
        if kind == "ecu":
            out.setdefault("ecu", []).append(rec)
        else:
            out[kind] = rec
    if not out:
        raise ValueError(f"--benchmarks {folder}: no benchmark JSON files in it")
    if len(machines) > 1:
        raise ValueError(f"--benchmarks {folder}: the files come from different machines")
    out["ecu"] = sorted(out.get("ecu", []), key=lambda r: (r["system"], r.get("core", "python")))
    return {"machine": json.loads(machines.pop()), **out}


# -- rendering ---------------------------------------------------------------------------

def _seeds(seeds) -> str:
    seeds = sorted(set(seeds))
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}–{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds))


def _median_of(runs: int) -> str:
    return f"median of {runs} runs" if runs > 1 else "one run"


def _g(x: float) -> str:
    return f"{x:.3g}"


def _no_evaluation(source: Path = EVALUATION) -> str:
    flag = {ROBUSTNESS: "--robustness", ROAD_RESULTS: "--road"}.get(source, "--evaluation")
    return (f"*No evaluation in `{source}`: run `ecu-diag evaluate` and "
            f"`truck-bench docs {flag} DIR/report.json`.*\n")


def _no_benchmarks() -> str:
    return f"*No benchmark figures in `{BENCHMARKS}`: run `make bench`, then `make docs`.*\n"


def _paper_rows(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r["study"] in (FAULT_FREE, DELAYS)]


def _studies_caption(rows: list[dict]) -> str:
    ff = [r for r in rows if r["study"] == FAULT_FREE]
    dl = [r for r in rows if r["study"] == DELAYS]
    parts = []
    if ff:
        parts.append(f"fault-free FTP75, {_seeds(r['seed'] for r in ff)}")
    if dl:
        t = [r["fault_time_s"] for r in dl]
        parts.append(f"each fault at a random time in {min(t):.0f}–{max(t):.0f} s, "
                     f"{_seeds(r['seed'] for r in dl)}")
    return "; ".join(parts)


def evaluation_system(rows: list[dict] | None, system: int) -> str:
    from bench.summary import activation, system_table
    if rows is None:
        return _no_evaluation()
    paper = _paper_rows(rows)
    mine = [r for r in paper if r["system"] == system]
    if not mine:
        return f"*System {system} is not in `{EVALUATION}`.*\n"
    lines = [f"From `{EVALUATION}`: {len(mine)} runs ({_studies_caption(mine)}). Delays are "
             "from each run's fault time; the spec's column is for a fault at 400 s.", ""]
    lines += system_table(paper, system) + ["", activation(paper, system) + "."]
    return "\n".join(lines) + "\n"


def statistics(rows: list[dict] | None, section: str, source: Path = EVALUATION) -> str:
    """A section of report.md (bench.report) without its heading or figures."""
    from bench import report
    if rows is None:
        return _no_evaluation(source)
    fn = {"rates": report.rates_section, "delays": report.delay_section,
          "detectability": report.detectability_section, "mismatch": report.mismatch_section}[section]
    lines = fn(rows)
    if not lines:
        return f"*No {section} study in `{source}`.*\n"
    body = lines[1:] if lines[0].startswith("## ") else lines
    while body and not body[0]:
        body = body[1:]
    return "\n".join(body).rstrip() + "\n"


def _ecu_p99(bench: dict | None, system: int) -> str:
    for rec in (bench or {}).get("ecu", []):
        if rec["system"] == system and rec.get("core", "python") == "python":
            return f"{rec['p99_us']:.0f} µs"
    return "–"


def _pairs(robustness: list[dict]) -> dict[tuple, dict[bool, dict]]:
    """The runs both diagnoses made, by (what they drew, system, run): envelope draws by
    index, FTP75 runs by fault and seed; {key: {robust: row}} with both present."""
    runs: dict[tuple, dict[bool, dict]] = {}
    for r in robustness:
        kind = r["study"].rsplit("_", 1)[0]
        run = r["draw"]["index"] if "index" in r["draw"] else (r["fault"], r["seed"])
        runs.setdefault((kind, r["system"], json.dumps(run)), {})[bool(r.get("robust"))] = r
    return {k: v for k, v in runs.items() if len(v) == 2}


def _counts(rows: list[dict]) -> tuple[str, str, str]:
    from bench.stats import upper_bound
    ff = [r for r in rows if r["fault"] is None]
    fr = [r for r in rows if r["fault"] is not None]
    k, w = sum(r["false_alarm"] for r in ff), sum(bool(r["wrong_dtcs"]) for r in rows)
    iso = sum(r["isolation_time_s"] is not None for r in fr)
    fa = f"{k}/{len(ff)} (≤ {100 * upper_bound(k, len(ff)):.1f} %)" if ff else "–"
    return fa, f"{w}/{len(rows)} (≤ {100 * upper_bound(w, len(rows)):.1f} %)", (
        f"{iso}/{len(fr)}" if fr else "–")


def _arrow(robust: str, nominal: str) -> str:
    return robust if robust == nominal == "–" else f"{robust} → {nominal}"


def paired(robustness: list[dict] | None) -> str:
    """Robust against the spec's tests on the very runs both made (``draw_name``)."""
    from bench.summary import distribution
    if robustness is None:
        return _no_evaluation(ROBUSTNESS)
    pairs = _pairs(robustness)
    if not pairs:
        return f"*No runs that both diagnoses made in `{ROBUSTNESS}`.*\n"
    names = {"envelope": "envelope draws", "delays": "FTP75, nominal plant, a fault at a random time"}
    lines = ["On the runs both made (the same draws, seeds and fault times); a cell reads robust "
             "→ the spec's tests. Isolated: the candidate set is the true fault from then to the "
             "run's end. Bounds: one-sided 95 % Clopper–Pearson.", "",
             "| runs | system | runs | fault-free runs with a false alarm | runs with a wrong DTC "
             "| fault runs isolated | median isolation delay |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for kind, system in sorted({(k, s) for k, s, _ in pairs}):
        mine = [v for (k, s, _), v in pairs.items() if (k, s) == (kind, system)]
        cells = [_counts([v[robust] for v in mine]) for robust in (True, False)]
        med = []
        for robust in (True, False):
            fr = [v[robust] for v in mine if v[robust]["fault"] is not None]
            m = distribution(fr, "isolation_time_s")[1] if fr else None
            med.append("–" if not fr else ("never" if m is None else f"{_g(m)} s"))
        lines.append(f"| {names.get(kind, kind)} | {system} | {len(mine)} | "
                     + " | ".join(_arrow(a, b) for a, b in zip(*cells)) + f" | {_arrow(*med)} |")
    return "\n".join(lines) + "\n"


# -- the road on board: three configurations on the same runs (plans/road.toml) ----------

CONFIGURATIONS = ("nominal", "robust", "road")      # the spec's tests, robust, the road on board
ROAD_KINDS = {"wide": "wide envelope draws", "ftp75": "FTP75, the plant as the ECU's model"}


def configuration(row: dict) -> str:
    """Which of CONFIGURATIONS a row of an evaluation ran."""
    return "road" if row.get("road") else "robust" if row.get("robust") else "nominal"


def _by_configuration(rows: list[dict]) -> dict[tuple, list[dict]]:
    out: dict[tuple, list[dict]] = {}
    for r in rows:
        out.setdefault((r["study"].rsplit("_", 1)[0], r["system"], configuration(r)), []).append(r)
    return out


def _delays(rows: list[dict]) -> str:
    from bench.summary import distribution
    fr = [r for r in rows if r["fault"] is not None]
    if not fr:
        return "–"
    _, med, p90, _ = distribution(fr, "isolation_time_s")
    return " / ".join("never" if x is None else f"{_g(x)} s" for x in (med, p90))


def road_compare(rows: list[dict] | None) -> str:
    """Each system's false alarms, wrong DTCs, isolations and delays in each configuration,
    on the same runs (draw_name)."""
    if rows is None:
        return _no_evaluation(ROAD_RESULTS)
    groups = _by_configuration(rows)
    lines = ["Bounds: one-sided 95 % Clopper–Pearson. Isolated: the candidate set is the true "
             "fault from then to the run's end; a delay counts from the fault's start, a run "
             "never isolated as infinite. System 1 reads no road signal: its road on board is "
             "its robust diagnosis.", "",
             "| runs | system | configuration | runs | fault-free runs with a false alarm | "
             "runs with a wrong DTC | fault runs isolated | isolation delay, median / p90 |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for kind in [k for k in ROAD_KINDS if any(g[0] == k for g in groups)]:
        for system in sorted({g[1] for g in groups if g[0] == kind}):
            for conf in CONFIGURATIONS:
                mine = groups.get((kind, system, conf))
                if not mine:
                    continue
                fa, wrong, iso = _counts(mine)
                lines.append(f"| {ROAD_KINDS[kind]} | {system} | {conf} | {len(mine)} | {fa} | "
                             f"{wrong} | {iso} | {_delays(mine)} |")
    return "\n".join(lines) + "\n"


def road_headline(rows: list[dict] | None) -> str:
    """The README's line of plans/road.toml: each system across the wide envelope, the
    three configurations side by side."""
    if rows is None:
        return _no_evaluation(ROAD_RESULTS)
    groups = _by_configuration(rows)
    systems = sorted({g[1] for g in groups if g[0] == "wide"})
    if not systems:
        return f"*No wide envelope draws in `{ROAD_RESULTS}`.*\n"
    lines = ["Across the wide envelope (grades to ±8 %, 15–44 t, the plant off the model; "
             f"`{ROAD_RESULTS}`, [docs/road.md](docs/road.md)), on the same draws, the spec's "
             "tests → robust → the road on board (System 1 has no road signals):", "",
             "| system | fault-free draws with a false alarm | draws with a wrong DTC | "
             "fault draws isolated | isolation delay, median / p90 |",
             "| --- | --- | --- | --- | --- |"]
    for system in systems:
        cells = [[_counts(groups[("wide", system, c)])[i] for c in CONFIGURATIONS
                  if ("wide", system, c) in groups] for i in range(3)]
        delays = [_delays(groups[("wide", system, c)]) for c in CONFIGURATIONS
                  if ("wide", system, c) in groups]
        lines.append(f"| {system} | " + " | ".join(" → ".join(c) for c in cells)
                     + " | " + " → ".join(delays) + " |")
    return "\n".join(lines) + "\n"


def road_faults(rows: list[dict] | None) -> str:
    """Per fault: the share of its runs isolated and the median delay, each configuration
    side by side."""
    from bench.summary import distribution
    if rows is None:
        return _no_evaluation(ROAD_RESULTS)
    groups = _by_configuration(rows)
    lines = ["A cell: fault runs isolated, and the median isolation delay (a run never "
             "isolated counting as infinite); – where the configuration does not diagnose "
             "the fault.", "",
             "| runs | system | fault | " + " | ".join(CONFIGURATIONS) + " |",
             "| --- | --- | --- | " + " | ".join("---" for _ in CONFIGURATIONS) + " |"]
    for kind in [k for k in ROAD_KINDS if any(g[0] == k for g in groups)]:
        for system in sorted({g[1] for g in groups if g[0] == kind}):
            faults = sorted({r["fault"] for c in CONFIGURATIONS for r in groups.get((kind, system, c), [])
                             if r["fault"] is not None})
            for fault in faults:
                cells = []
                for conf in CONFIGURATIONS:
                    fr = [r for r in groups.get((kind, system, conf), []) if r["fault"] == fault]
                    if not fr:
                        cells.append("–")
                        continue
                    n, med, _, _ = distribution(fr, "isolation_time_s")
                    cells.append(f"{n}/{len(fr)} ({100 * n / len(fr):.0f} %), "
                                 + ("never" if med is None else f"{_g(med)} s"))
                lines.append(f"| {ROAD_KINDS[kind]} | {system} | {fault} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _robust_line(robustness: list[dict] | None) -> str:
    """The shipped robust diagnosis across the envelope, beside the spec's tests on the
    same draws."""
    pairs = _pairs(robustness or [])
    env = {s for k, s, _ in pairs if k == "envelope"}
    if not env:
        return ""
    out = ["", "Across the operating envelope (cycles, ±3 % grades, energy management, the plant "
           f"off the model; `{ROBUSTNESS}`, [docs/robustness.md](docs/robustness.md)), robust "
           "as shipped → the spec's tests, on the same draws:", "",
           "| system | draws | fault-free draws with a false alarm | draws with a wrong DTC | "
           "fault draws isolated |", "| --- | --- | --- | --- | --- |"]
    for system in sorted(env):
        mine = [v for (k, s, _), v in pairs.items() if k == "envelope" and s == system]
        cells = [_counts([v[robust] for v in mine]) for robust in (True, False)]
        out.append(f"| {system} | {len(mine)} | " + " | ".join(_arrow(a, b) for a, b in zip(*cells)) + " |")
    alone = []
    for system in sorted(env):
        mine = [r for r in robustness or [] if r["system"] == system and r.get("robust")
                and r["study"].rsplit("_", 1)[0] == "envelope"]
        fa, wrong, iso = _counts(mine)
        alone.append(f"System {system} {fa} false alarms, {wrong} wrong DTCs, {iso} isolated")
    out += ["", f"Robust on every draw it ran: {'; '.join(alone)}."]
    return "\n".join(out) + "\n"


def _shipped_line(rows: list[dict]) -> str:
    """The shipped (robust) diagnosis on the fault-free FTP75 seeds of FAULT_FREE_ROBUST."""
    from bench.stats import upper_bound
    mine = [r for r in rows if r["study"] == FAULT_FREE_ROBUST]
    if not mine:
        return ""
    parts = []
    for system in sorted({r["system"] for r in mine}):
        rs = [r for r in mine if r["system"] == system]
        k, w, n = sum(r["false_alarm"] for r in rs), sum(bool(r["wrong_dtcs"]) for r in rs), len(rs)
        parts.append(f"System {system} {k}/{n} (≤ {100 * upper_bound(k, n):.2f} %) with a false "
                     f"alarm, {w}/{n} (≤ {100 * upper_bound(w, n):.2f} %) with a wrong DTC")
    return (f"\nThe diagnosis as shipped (robust) on fault-free FTP75, "
            f"{_seeds(r['seed'] for r in mine)} (`{EVALUATION}`): " + "; ".join(parts) + ".")


def headline(rows: list[dict] | None, bench: dict | None,
             robustness: list[dict] | None = None) -> str:
    from bench.summary import distribution
    from bench.stats import upper_bound
    lines = ["| system | fault-free FTP75 runs with a false alarm | runs with a wrong DTC (of "
             "these and the fault runs) | faults isolated in ≥ 90 % of runs | median isolation "
             "delay, range over the faults | ECU cost per tick, p99 |",
             "| --- | --- | --- | --- | --- | --- |"]
    for system in (1, 2, 3):
        mine = [r for r in rows or [] if r["system"] == system]
        if not mine:
            continue
        ff = [r for r in mine if r["study"] == FAULT_FREE]
        k = sum(r["false_alarm"] for r in ff)
        fa = f"{k}/{len(ff)} (≤ {100 * upper_bound(k, len(ff)):.1f} %)" if ff else "–"
        nominal = [r for r in mine if r["study"] in (FAULT_FREE, DELAYS)]
        w = sum(bool(r["wrong_dtcs"]) for r in nominal)
        wrong = (f"{w}/{len(nominal)} (≤ {100 * upper_bound(w, len(nominal)):.1f} %)"
                 if nominal else "–")
        faults: dict[str, list[dict]] = {}
        for r in mine:
            if r["study"] == DELAYS:
                faults.setdefault(r["fault"], []).append(r)
        good = sum(distribution(g, "isolation_time_s")[0] >= 0.9 * len(g) for g in faults.values())
        meds = [m for g in faults.values() if (m := distribution(g, "isolation_time_s")[1]) is not None]
        delay = f"{_g(min(meds))}–{_g(max(meds))} s" if meds else ("never" if faults else "–")
        if not faults:
            good_cell = "–"
        else:
            good_cell = f"{good}/{len(faults)}"
        lines.append(f"| {system} | {fa} | {wrong} | {good_cell} | {delay} | "
                     f"{_ecu_p99(bench, system)} |")
    if rows is None:
        lines = [_no_evaluation().rstrip()]
    else:
        lines += ["", "The spec's tests (`robust = false`) on the plant as the ECU's model: "
                  f"{_studies_caption(rows)} (`{EVALUATION}`). Bounds: one-sided 95 % "
                  "Clopper–Pearson. Off the model (mismatch, other cycles, grades, energy management) see "
                  "[docs/evaluation.md](docs/evaluation.md)."]
    shipped = _shipped_line(rows or [])
    if shipped:
        lines.append(shipped)
    robust = _robust_line(robustness)
    if robust:
        lines.append(robust)
    if bench and "plant" in bench:
        p = bench["plant"]
        lines.append(f"The plant alone runs {p['cycle'].upper()} at {p['realtime_factor']:.0f}× "
                     f"real time ({_median_of(p['runs'])}; `{BENCHMARKS}`, {_machine(bench)}).")
        if "evaluate" in bench:
            big = max(bench["evaluate"]["batch"], key=lambda r: r["seeds"])
            lines[-1] += (f" An evaluation of {big['seeds']} fault-free FTP75 seeds × 3 systems "
                          f"takes {big['wall_min']:.1f} min on {big['workers']} workers "
                          f"({big['runs_per_min']:.0f} runs a minute).")
    else:
        lines.append(_no_benchmarks().rstrip())
    return "\n".join(lines) + "\n"


def _machine(bench: dict) -> str:
    m = bench["machine"]
    return f"{m['cpu']}, {m['cores']} cores, Python {m['python']}"


def benchmarks(bench: dict | None) -> str:
    if not bench:
        return _no_benchmarks()
    rows = ["| benchmark | measured | target |", "| --- | --- | --- |"]
    if "plant" in bench:
        p = bench["plant"]
        rows += [f"| plant alone, {p['cycle'].upper()} at 80 Hz with sensors and noise "
                 f"(`bench_plant.py`) | {p['realtime_factor']:.0f}× real time: {p['sim_s']:.0f} s "
                 f"in {p['wall_s_median']:.2f} s wall, {_median_of(p['runs'])} "
                 f"({p['wall_s_min']:.2f}–{p['wall_s_max']:.2f}), {p['ticks']} ticks | "
                 f"{p['targets']['realtime_factor']} |",
                 f"| plant peak memory (`bench_plant.py`) | {p['peak_rss_mb']:.0f} MB RSS | "
                 f"{p['targets']['peak_rss_mb']} |"]
    for e in bench.get("ecu", []):
        core = e.get("core", "python")
        on = "" if core == "python" else f" on the C core (`{core}`)"
        flag = "" if core == "python" else f" --core {core}"
        alone = (f"; the ECU alone p50 {e['ecu_p50_us']:.0f} µs, p99 {e['ecu_p99_us']:.0f} µs"
                 if "ecu_p50_us" in e else "")
        beside = ""
        if "baseline" in e:
            b = e["baseline"]
            beside = (f"; the Python core beside it: p50 {b['p50_us']:.0f} µs, p99 "
                      f"{b['p99_us']:.0f} µs (C / Python: p50 {e['p50_us'] / b['p50_us']:.2f}, "
                      f"p99 {e['p99_us'] / b['p99_us']:.2f}), frames sent "
                      f"{'identical' if e.get('frames_identical') else 'different'}")
        rows.append(f"| ECU cost per tick, System {e['system']}{on} ({e['tests']} tests; receive, "
                    f"check, decode, diagnose, pack, send; `bench_ecu.py --system {e['system']}{flag}`) | "
                    f"p50 {e['p50_us']:.0f} µs, p99 {e['p99_us']:.0f} µs, max {e['max_us']:.0f} "
                    f"µs over {e['ticks']} ticks{alone}{beside} | {e['target']} |")
    if "loop" in bench:
        lp = bench["loop"]
        rows.append(f"| plant and ECU over the hub, accelerated, {lp['sim_s']:.0f} s of FTP75 "
                    f"(`bench_loop.py`) | {lp['realtime_factor']:.1f}× real time, "
                    f"{_median_of(lp['runs'])}; {lp['frames']} plant frames, ECU got {lp['ecu_ticks']} "
                    f"of {lp['plant_ticks']} ticks, {lp['refused']} refused, {lp['timeouts']} "
                    f"timeouts | {lp['target']} |")
    if "loop_realtime" in bench:
        lr = bench["loop_realtime"]
        rows.append(f"| plant and ECU over the hub, real time, {lr['sim_s']:.0f} s of FTP75 "
                    f"(`bench_loop.py --realtime`) | {lr['deadline_misses_over_5ms']} ticks more "
                    f"than 5 ms late (worst {lr['worst_lateness_ms']:.2f} ms); ECU got "
                    f"{lr['ecu_ticks']} of {lr['plant_ticks']} ticks, {lr['refused']} refused, "
                    f"{lr['timeouts']} timeouts | {lr['target']} |")
    if "hub" in bench:
        h = bench["hub"]
        rows.append(f"| the hub's memory with a client that never reads, plant and ECU over it, "
                    f"{h['sim_time_s']:.0f} s of FTP75 accelerated (`bench_hub.py`) | "
                    f"{h['hub_rss_start_mb']:.0f} MB RSS at the start, {h['hub_rss_peak_mb']:.0f} MB "
                    f"at most; {h['stalled_clients']} stalled client, {h['dropped_frames']} frames dropped "
                    f"for it; "
                    f"{h['plant_frames']} plant frames in {h['wall_s']:.0f} s, ECU got "
                    f"{h['ecu_ticks']} of {h['ticks']} ticks | {h['target']} |")
    if "view" in bench:
        v = bench["view"]
        acc, base, log = v["accelerated"], v["baseline"], v["playback"]
        for rt in v["real_time"]:
            p99 = ", ".join(f"{x['p99']:.0f}" for x in rt["oldest_ms"])
            newest = ", ".join(f"{x['p99']:.0f}" for x in rt["latency_ms"])
            rows.append(f"| `truck-bench view` in chromium, real time, {rt['seconds']:.0f} s of "
                        f"FTP75, {rt['pages']} browser{'s at once' if rt['pages'] > 1 else ''} "
                        f"(`bench_view.py`) | frame to screen p99 {p99} ms (the oldest frame of "
                        f"an update), {newest} ms (the newest) | "
                        + ("p99 ≤ 250 ms |" if rt["pages"] == 1 else "several at once, each bounded |"))
        rows.append(f"| the view followed an accelerated run of {acc['sim_time_s']:.0f} s (FTP75 "
                    f"twice; `bench_view.py`) | {acc['realtime_factor']:.1f}× real time with it, "
                    f"{base['realtime_factor']:.1f}× without it in the same run; {acc['stalled']} "
                    f"stalled, the senders held back {acc['held_back']} times; frame to screen "
                    f"p99 {acc['oldest_ms']['p99']:.0f} ms; the page counted {acc['page_frames']} of "
                    f"{acc['plant_frames'] + acc['ecu_frames']} frames and showed the last "
                    f"{acc['catch_up_s']:.1f} s after the ECU stopped; the view's RSS "
                    f"{acc['view_rss_mb']['start']:.0f} → {acc['view_rss_mb']['peak']:.0f} MB at most, "
                    f"the page's JS heap {acc['page_heap_mb']['start']:.1f} → "
                    f"{acc['page_heap_mb']['peak']:.1f} MB at most | no stall, never held back, "
                    f"every frame, flat |")
        rows.append(f"| that run's log ({log['log_frames']} frames) played by the view as a "
                    f"{log['pace']:g}× run (`bench_view.py`) | {log['wall_s']:.1f} s "
                    f"(due {log['due_s']:.1f} s); the page counted {log['page_frames']} frames | "
                    f"on time, every frame |")
    if "evaluate" in bench:
        ev = bench["evaluate"]
        t = ev["targets"]
        for r in ev["batch"]:
            rows.append(f"| the evaluation end to end: {r['seeds']} fault-free FTP75 seeds × 3 systems "
                        f"through `ecu-diag evaluate` on {r['workers']} workers, the batch path "
                        f"(`--core c`; `bench_evaluate.py`) | {r['wall_min']:.2f} min wall, "
                        f"{r['runs_per_min']:.0f} runs a minute; the evaluating process at most "
                        f"{r['parent_peak_mb']:.0f} MB, a worker at most {r['worker_peak_mb']:.0f} MB "
                        f"(peak RSS) | {t['wall_1000_min']} for 1000 seeds; {t['parent_peak_mb']}; "
                        f"{t['worker_peak_mb']} |")
        if "python" in ev:
            py = ev["python"]
            rows.append(f"| the same on the Python reference path, tick by tick (`--core python`), "
                        f"{py['seeds']} seeds, in the same run (`bench_evaluate.py`) | "
                        f"{py['wall_min']:.2f} min wall, {py['runs_per_min']:.1f} runs a minute: the "
                        f"batch path makes {ev['speedup']:.1f}× as many | {t['speedup']} |")
        pl = ev["plant_eudc_10s"]
        rows.append(f"| `plant-sim run --cycle eudc --duration 10` as a whole process, compiled code "
                    f"cached (`bench_evaluate.py`) | {pl['median_s']:.2f} s wall, "
                    f"{_median_of(pl['runs'])}; a process that only calls one cached numba "
                    f"function on an array: {pl['numba_floor_median_s']:.2f} s | "
                    f"{t['plant_eudc_10s_wall_s']} |")
    if "dask" in bench:
        for c in bench["dask"]["clusters"]:
            same = ""
            if "rows_equal_local" in c:
                same = (f"; its {c['runs']} rows {'equal' if c['rows_equal_local'] else 'differ from'}"
                        f" those of the local pool ({c['local_wall_min']:.2f} min)")
            rows.append(f"| the evaluation on a Dask scheduler and {c['workers']} worker"
                        f"{'s' if c['workers'] > 1 else ''} of one thread on this machine, "
                        f"{c['seeds']} fault-free FTP75 seeds × 3 systems (`bench_dask.py`) | "
                        f"{c['wall_min']:.2f} min wall, {c['runs_per_min']:.0f} runs a minute{same} | "
                        f"the local pool's rows |")
    return "\n".join([f"Machine: {_machine(bench)}.", ""] + rows) + "\n"


def evaluation_memory(bench: dict | None) -> str:
    """The resident memory of the evaluating process and of its workers over each
    end-to-end evaluation of bench_evaluate.py, against the runs done."""
    if not bench or "evaluate" not in bench:
        return _no_benchmarks()
    lines = [f"Resident memory (VmRSS, MB) sampled every 0.5 s through each evaluation of "
             f"`bench_evaluate.py`, at about every twentieth of its jobs ({_machine(bench)}).", "",
             "| seeds | jobs done | evaluating process | its workers |", "| --- | --- | --- | --- |"]
    for r in bench["evaluate"]["batch"]:
        for c in r["curve"]:
            workers = ", ".join(f"{w:.0f}" for w in c["workers_mb"] if w > 20) or "–"
            lines.append(f"| {r['seeds']} | {c['jobs_done']} | {c['parent_mb']:.0f} | {workers} |")
    lines += ["", "(The workers' list leaves out the pool's resource tracker, of about 13 MB.)"]
    return "\n".join(lines) + "\n"


def complexity(bench: dict | None) -> str:
    if not bench or "complexity" not in bench:
        return _no_benchmarks()
    c = bench["complexity"]
    rows = [f"{c['seconds']:.0f} s of FTP75 ticks through each system's step "
            f"(`truck-bench complexity`; {_machine(bench)}).", "",
            "| system | tests | of them dynamic | scalar states | step p50 | step p99 |",
            "| --- | --- | --- | --- | --- | --- |"]
    for r in c["rows"]:
        rows.append(f"| {r['system']} | {r['tests']} | {r['dynamic_tests']} | {r['states']} | "
                    f"{r['step_us_p50']:.1f} µs | {r['step_us_p99']:.1f} µs |")
    return "\n".join(rows) + "\n"


FIRMWARE_ROW_KEYS = ("system", "flash_bytes", "ram_bytes", "state_bytes", "stack_step_bytes",
                     "stack_com_bytes", "m4_step_p50", "m4_step_p99", "m4_step_max", "m4_com_p50",
                     "m4_com_max", "host_x86_per_tick", "host_step_p50_us", "host_step_p99_us")
EQUIVALENCE_KEYS = ("system", "runs", "ticks", "double_max_rel", "double_same", "float_same_dtcs",
                    "float_same_final", "onset_diffs", "onset_missing", "isolation_diffs",
                    "candidate_ticks", "max_dTJ_small", "max_dTJ_rel_beyond", "max_dTJ")


def check_firmware(rec, path: Path) -> dict:
    """A benchmarks/bench_firmware.py --json record with what the table reads."""
    if (not isinstance(rec, dict) or rec.get("benchmark") != "firmware"
            or not isinstance(rec.get("rows"), list) or not rec["rows"]
            or not all(k in rec for k in ("frames", "instructions_per_count", "machine"))):
        raise ValueError(f"{path}: not a record of benchmarks/bench_firmware.py --json")
    for i, r in enumerate(rec["rows"]):
        missing = [k for k in FIRMWARE_ROW_KEYS if not isinstance(r, dict) or k not in r]
        if missing:
            raise ValueError(f"{path}: row {i} has no {', '.join(missing)}")
    return rec


def check_equivalence(summary, path: Path) -> list[dict]:
    """The summary of a truck-bench equivalence report with what the table reads."""
    if not isinstance(summary, list) or not summary:
        raise ValueError(f"{path}: not the summary of a truck-bench equivalence report.json")
    for i, s in enumerate(summary):
        missing = [k for k in EQUIVALENCE_KEYS if not isinstance(s, dict) or k not in s]
        if missing:
            raise ValueError(f"{path}: summary line {i} has no {', '.join(missing)}")
    return summary


def firmware(record: dict | None) -> str:
    """The C core per system on the Cortex-M4F (benchmarks/bench_firmware.py)."""
    if not record:
        return (f"*No firmware figures in `{FIRMWARE}`: run `python benchmarks/bench_firmware.py "
                f"--json out/bench/firmware.json`, then `make docs`.*\n")
    rows = [f"On {record['frames']} (`benchmarks/bench_firmware.py`; {_machine(record)}). "
            f"Instructions: SysTick under QEMU `-icount shift=0`, {record['instructions_per_count']} "
            "instructions a count; host: callgrind, x86-64, and CLOCK_MONOTONIC, the float "
            f"build, medians of {record.get('repeat', 1)} runs.", "",
            "| system | flash | RAM (core) | state (application's) | stack a tick | "
            "M4 instructions a step p50 / p99 / max | M4 instructions of Com a tick p50 / max | "
            "x86 instructions a step (mean) | host step p50 / p99 |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in record["rows"]:
        rows.append(f"| {r['system']} | {r['flash_bytes']} B | {r['ram_bytes']} B | "
                    f"{r['state_bytes']} B | {max(r['stack_step_bytes'], r['stack_com_bytes'])} B "
                    f"(step {r['stack_step_bytes']}, Com {r['stack_com_bytes']}) | "
                    f"{r['m4_step_p50']} / {r['m4_step_p99']} / {r['m4_step_max']} | "
                    f"{r['m4_com_p50']} / {r['m4_com_max']} | {r['host_x86_per_tick']} | "
                    f"{r['host_step_p50_us']} / {r['host_step_p99_us']} µs |")
    return "\n".join(rows) + "\n"


def equivalence(summary: list[dict] | None) -> str:
    """The C core against the Python on whole runs (bench/equivalence.py)."""
    if not summary:
        return (f"*No equivalence figures in `{EQUIVALENCE}`: run `truck-bench equivalence "
                f"--report out/equivalence`, then `truck-bench docs --equivalence "
                f"out/equivalence/report.json`.*\n")
    rows = ["| system | runs | ticks | double: largest relative difference | double: runs the "
            "same on every tick and DTC | float32: same DTCs | same final candidates | alarm "
            "onsets, C - Python [ticks: tests] | onsets on one side only | isolation, C - Python "
            "[ticks: runs] | ticks with other candidates | largest \\|d(T/J)\\| at T/J <= 1 | "
            "beyond, relative | largest \\|d(T/J)\\| |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    fmt = lambda d: ", ".join(f"{k}: {v}" for k, v in d.items()) or "none"      # noqa: E731
    for s in summary:
        d, name, tj = s["max_dTJ"]
        rows.append(f"| {s['system']} | {s['runs']} | {s['ticks']} | {s['double_max_rel']:.3g} | "
                    f"{s['double_same']} | {s['float_same_dtcs']} | {s['float_same_final']} | "
                    f"{fmt(s['onset_diffs'])} | {s['onset_missing']} | {fmt(s['isolation_diffs'])} | "
                    f"{s['candidate_ticks']} | {s['max_dTJ_small']:.3g} | "
                    f"{s['max_dTJ_rel_beyond']:.3g} | {d:.3g} ({name} at T/J {tj:.4g}) |")
    return "\n".join(rows) + "\n"


def concepts(result: dict | None) -> str:
    """The structural comparison of the vehicle concepts, a row per system and concept."""
    if not result:
        return f"(no {CONCEPTS}: run ecu-diag structure --concepts --json {CONCEPTS})\n"
    rows = ["| system | concept | relations | redundancy | MSOs | not detectable | "
            "not isolable |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for number in next(iter(result.values()))["systems"]:
        for name, c in result.items():
            a = c["systems"][number]
            classes = "; ".join("{" + ", ".join(k) + "}" for k in a["isolability_classes"])
            rows.append(f"| {number} | {name} | {a['n_relations']} | {a['redundancy']} | "
                        f"{a['n_msos']} | {', '.join(a['not_detectable']) or 'none'} | "
                        f"{classes or 'none'} |")
    return "\n".join(rows) + "\n"


def _no_road() -> str:
    return f"(no {ROAD}: run ecu-diag structure --road-analysis --json {ROAD})\n"


def _sets(sets: list[list[str]]) -> str:
    return ", ".join("{" + ", ".join(s) + "}" for s in sets)


def _status(v: dict) -> str:
    if v["is_pso"]:
        return "MSO" if v["is_mso"] else f"PSO, redundancy {v['redundancy']}"
    return "not a PSO" + (f": needs {', '.join(v['needs'])}" if v["needs"] else "")


def _leaves(not_detectable: list[str], not_isolable: list[str]) -> str:
    parts = ([f"{', '.join(not_detectable)} not detectable"] if not_detectable else []) + (
        [f"not isolable {', '.join(not_isolable)}"] if not_isolable else [])
    return "; ".join(parts) or "full"


def road_structure(result: dict | None) -> str:
    """Each system under both road assumptions: a table a system, a column an assumption."""
    if not result:
        return _no_road()
    out = []
    for n, s in result["systems"].items():
        k, u = s["known"], s["unknown"]
        rows = [f"**System {n}** ({', '.join(k['sensors'])})", "",
                f"| | {k['assumption']} | {u['assumption']} |", "| --- | --- | --- |"]
        for label, f in (("relations / unknowns", lambda a: f"{a['n_relations']} / {a['n_unknowns']}"),
                         ("redundancy", lambda a: str(a["redundancy"])),
                         ("MSOs", lambda a: str(a["n_msos"])),
                         ("not detectable", lambda a: ", ".join(a["not_detectable"]) or "none"),
                         ("not isolable", lambda a: ", ".join(a["not_isolable"]) or "none")):
            rows.append(f"| {label} | {f(k)} | {f(u)} |")
        for t in k["tests"]:
            rows.append(f"| {t} | {_status(k['tests'][t])} | {_status(u['tests'][t])} |")
        rows.append("| the decision structure of the valid tests | "
                    + " | ".join(_leaves(a["tests_not_detected"], a["tests_not_isolable"]) for a in (k, u))
                    + " |")
        out.append("\n".join(rows))
    return "\n\n".join(out) + "\n"


def road_placement(result: dict | None) -> str:
    """The road signals' placement with the road unknown: what each set leaves in each
    system, for the candidates faulty and on top of each fault-free source; then the
    toolbox's own placement on top of each set that makes the model determined."""
    if not result:
        return _no_road()
    systems = list(result["systems"])
    out = []
    for variant in result["systems"][systems[0]]["placement"]:
        beneath = result["systems"][systems[0]]["placement"][variant]["beneath"]
        title = (f"On top of {', '.join(beneath)} (no fault of its own), faulty candidates added"
                 if beneath else "The candidates, each faulty")
        cells: dict[tuple, dict[str, str]] = {}
        for n in systems:
            p = result["systems"][n]["placement"][variant]
            for r in p["smaller_sets"]:
                cells.setdefault(tuple(r["sensors"]), {})[n] = _leaves(r["not_detectable"], r["not_isolable"])
            for s in p["smallest_sets"]:
                cells.setdefault(tuple(s), {})[n] = f"**full** (smallest, {p['smallest_size']})"
        rows = [f"{title}:", "", "| set | " + " | ".join(f"System {n}" for n in systems) + " |",
                "| --- |" + " --- |" * len(systems)]
        for combo in sorted(cells, key=lambda c: (len(c), c)):
            rows.append(f"| {_sets([list(combo)])} | "
                        + " | ".join(cells[combo].get(n, "–") for n in systems) + " |")
        out.append("\n".join(rows))
    rows = ["The toolbox's SensorPlacementIsolability on top of each smallest set that makes the "
            "model determined (its sets with that set), beside the exhaustive search's minimal sets "
            "containing it:", "",
            "| system | on top of | the toolbox's sets | agrees |", "| --- | --- | --- | --- |"]
    for n in systems:
        for p in result["systems"][n]["placement"].values():
            for t in p["toolbox"]:
                found = _sets([p["beneath"] + s for s in t["toolbox_sets"]])
                agrees = "yes" if t["agrees"] else "NO: the search gives " + _sets(
                    [p["beneath"] + s for s in t["search_sets"]])
                rows.append(f"| {n} | {_sets([p['beneath'] + t['below']])} | {found} | {agrees} |")
    out.append("\n".join(rows))
    legend = ("(–: not searched, a smaller set gives full isolability. {a, b}: neither can be isolated "
              "from the other; a>b: a cannot be isolated from b, b can from a.)")
    return "\n\n".join(out) + "\n\n" + legend + "\n"


def vehicles(record: dict | None) -> str:
    """Each shipped vehicle on FTP75 and EUDC (benchmarks/bench_vehicles.py)."""
    if not record:
        return f"(no {VEHICLES}: run python benchmarks/bench_vehicles.py --json {VEHICLES})\n"
    m = record["machine"]
    rows = ["| vehicle | concept | cycle | fuel [l/100 km] | speed error RMS / max [km/h] | "
            "final SoC | energy balance | halving the step: fuel / SoC | real time |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in record["rows"]:
        rows.append(f"| {r['vehicle']} | {r['concept']} | {r['cycle']} | "
                    f"{r['fuel_l_per_100km']:.1f} | {r['rms_speed_error_kmh']:.2f} / "
                    f"{r['max_speed_error_kmh']:.2f} | {r['final_soc']:.3f} | "
                    f"{100 * r['energy_balance_error']:+.4f} % | "
                    f"{100 * r['halved_step_fuel_change']:.3f} % / "
                    f"{100 * r['halved_step_soc_change']:.3f} % | "
                    f"{r['realtime_factor']:.0f}× (median of {r['runs']}) |")
    rows += ["", f"Measured on {m['cpu']}, {m['cores']} cores, Python {m['python']}."]
    return "\n".join(rows) + "\n"


def vehicles_diagnosis(record: dict | None) -> str:
    """Each system, fault-free, on each vehicle with a gearbox (bench_vehicles.py)."""
    if not record or not record.get("diagnosis"):
        return f"(no diagnosis rows in {VEHICLES}: run benchmarks/bench_vehicles.py)\n"
    rows = ["| vehicle | seed | system | applies (calibration) | first alarm | confirmed DTCs |",
            "| --- | --- | --- | --- | --- | --- |"]
    for r in record["diagnosis"]:
        first = f"{r['first_alarm_s']:.1f} s" if r["first_alarm_s"] is not None else "none"
        rows.append(f"| {r['vehicle']} | {r['seed']} | {r['system']} | "
                    f"{'yes' if r['applies'] else 'no'} | {first} | "
                    f"{', '.join(r['confirmed_dtcs']) or 'none'} |")
    return "\n".join(rows) + "\n"


def renderers(rows: list[dict] | None, bench: dict | None,
              robustness: list[dict] | None = None, firmware_record: dict | None = None,
              equivalence_summary: list[dict] | None = None,
              concepts_result: dict | None = None, vehicles_record: dict | None = None,
              road_result: dict | None = None, road_rows: list[dict] | None = None) -> dict:
    out = {f"evaluation-system{n}": (lambda n=n: evaluation_system(rows, n)) for n in (1, 2, 3)}
    out.update({f"statistics-{k}": (lambda k=k: statistics(rows, k))
                for k in ("rates", "delays", "detectability", "mismatch")})
    out.update({f"robustness-{k}": (lambda k=k: statistics(robustness, k, ROBUSTNESS))
                for k in ("rates", "delays")})
    out["robustness-paired"] = lambda: paired(robustness)
    out.update({"headline": lambda: headline(rows, bench, robustness),
                "benchmarks": lambda: benchmarks(bench),
                "complexity": lambda: complexity(bench),
                "evaluation-memory": lambda: evaluation_memory(bench),
                "firmware": lambda: firmware(firmware_record),
                "equivalence": lambda: equivalence(equivalence_summary),
                "concepts": lambda: concepts(concepts_result),
                "road-structure": lambda: road_structure(road_result),
                "road-placement": lambda: road_placement(road_result),
                "road-compare": lambda: road_compare(road_rows),
                "road-faults": lambda: road_faults(road_rows),
                "road-headline": lambda: road_headline(road_rows),
                "vehicles": lambda: vehicles(vehicles_record),
                "vehicles-diagnosis": lambda: vehicles_diagnosis(vehicles_record)})
    return out


# -- pages -------------------------------------------------------------------------------

def pages(root: Path) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def render_page(text: str, blocks: dict, name: str) -> tuple[str, list[str]]:
    """``text`` with every generated block regenerated, and the names of those that changed."""
    changed = []

    def fill(m: re.Match) -> str:
        if m.group(2) not in blocks:
            raise ValueError(f"{name}: unknown generated block {m.group(2)!r} "
                             f"(known: {', '.join(blocks)})")
        body = blocks[m.group(2)]()
        if body != m.group(3):
            changed.append(m.group(2))
        return m.group(1) + body + m.group(4)

    new = BLOCK.sub(fill, text)
    opened = text.count("<!-- generated:")
    if opened != len(BLOCK.findall(text)):
        raise ValueError(f"{name}: a '<!-- generated: NAME -->' without its '<!-- end generated -->'")
    return new, changed


def _copy_rows(root: Path, report: Path, to: Path) -> None:
    src = report / "report.json" if report.is_dir() else report
    rows = check_rows(_read_json(src), src)
    (root / to).parent.mkdir(parents=True, exist_ok=True)
    kept = [{k: v for k, v in r.items() if k != "scenario_table"} for r in rows]   # draw says it
    (root / to).write_text("[\n" + ",\n".join(json.dumps(r, ensure_ascii=False)
                                              for r in kept) + "\n]\n")
    print(f"{to}: copied from {src}")


def check_vehicles(rec, path: Path) -> dict:
    if not isinstance(rec, dict) or rec.get("benchmark") != "vehicles" or not rec.get("rows"):
        raise ValueError(f"{path}: not a benchmarks/bench_vehicles.py --json record")
    return rec


def run(root: Path | None = None, evaluation: Path | None = None,
        benchmarks_dir: Path | None = None, check: bool = False,
        robustness: Path | None = None, firmware_json: Path | None = None,
        equivalence_json: Path | None = None, vehicles_json: Path | None = None,
        road_json: Path | None = None) -> int:
    root = Path(root) if root else ROOT
    if not (root / "docs").is_dir():
        raise ValueError(f"{root}: no docs/ folder (pass --root, the checkout)")
    if check and (evaluation or benchmarks_dir or robustness or firmware_json or equivalence_json
                  or vehicles_json or road_json):
        raise ValueError("--check writes nothing: leave out --evaluation, --robustness, --road, "
                         "--benchmarks, --firmware, --equivalence and --vehicles")
    if vehicles_json:
        rec = check_vehicles(_read_json(vehicles_json), vehicles_json)
        (root / VEHICLES).parent.mkdir(parents=True, exist_ok=True)
        (root / VEHICLES).write_text(json.dumps(rec, indent=1) + "\n")
        print(f"{VEHICLES}: copied from {vehicles_json}")
    if equivalence_json:
        rec = _read_json(equivalence_json)
        check_equivalence(rec.get("summary") if isinstance(rec, dict) else None, equivalence_json)
        (root / EQUIVALENCE).parent.mkdir(parents=True, exist_ok=True)
        (root / EQUIVALENCE).write_text(json.dumps(rec["summary"], indent=1) + "\n")
        print(f"{EQUIVALENCE}: the summary of {equivalence_json}")
    if firmware_json:
        rec = check_firmware(_read_json(firmware_json), firmware_json)
        (root / FIRMWARE).parent.mkdir(parents=True, exist_ok=True)
        (root / FIRMWARE).write_text(json.dumps(rec, indent=1) + "\n")
        print(f"{FIRMWARE}: copied from {firmware_json}")
    if evaluation:
        _copy_rows(root, evaluation, EVALUATION)
    if robustness:
        _copy_rows(root, robustness, ROBUSTNESS)
    if road_json:
        _copy_rows(root, road_json, ROAD_RESULTS)
    if benchmarks_dir:
        if not benchmarks_dir.is_dir():
            raise ValueError(f"--benchmarks {benchmarks_dir}: no such folder")
        (root / BENCHMARKS).parent.mkdir(parents=True, exist_ok=True)
        collected = collect_benchmarks(benchmarks_dir)
        (root / BENCHMARKS).write_text(json.dumps(collected, indent=1, ensure_ascii=False) + "\n")
        print(f"{BENCHMARKS}: collected from {benchmarks_dir}")
    rows = (check_rows(_read_json(root / EVALUATION), root / EVALUATION)
            if (root / EVALUATION).exists() else None)
    bench = _read_json(root / BENCHMARKS) if (root / BENCHMARKS).exists() else None
    robust_rows = (check_rows(_read_json(root / ROBUSTNESS), root / ROBUSTNESS)
                   if (root / ROBUSTNESS).exists() else None)
    fw = (check_firmware(_read_json(root / FIRMWARE), root / FIRMWARE)
          if (root / FIRMWARE).exists() else None)
    eq = (check_equivalence(_read_json(root / EQUIVALENCE), root / EQUIVALENCE)
          if (root / EQUIVALENCE).exists() else None)
    structural = _read_json(root / CONCEPTS) if (root / CONCEPTS).exists() else None
    fleet = (check_vehicles(_read_json(root / VEHICLES), root / VEHICLES)
             if (root / VEHICLES).exists() else None)
    road = _read_json(root / ROAD) if (root / ROAD).exists() else None
    road_rows = (check_rows(_read_json(root / ROAD_RESULTS), root / ROAD_RESULTS)
                 if (root / ROAD_RESULTS).exists() else None)
    blocks = renderers(rows, bench, robust_rows, fw, eq, structural, fleet, road, road_rows)
    stale = 0
    for page in pages(root):
        name = page.relative_to(root).as_posix()
        text = page.read_text()
        new, changed = render_page(text, blocks, name)
        if not changed:
            continue
        if check:
            print(f"{name}: generated block {', '.join(changed)} differs from docs/results/ "
                  f"(run truck-bench docs)")
            stale += 1
        else:
            page.write_text(new)
            print(f"{name}: regenerated {', '.join(changed)}")
    return 1 if stale else 0
