"""report.md (and report.html, bench.report_html) of an evaluation: rates with their
bounds, every wrong DTC, delay distributions and their CDFs, detectability over fault
magnitude, the model mismatch each system tolerates, the run figures, and the
per-scenario tables beside the spec's results.

Everything here is computed from the rows (report.json); ``truck-bench report DIR``
writes it again from a report folder's rows without running anything.
"""

from __future__ import annotations

from pathlib import Path

from bench.summary import activation, delays, distribution, system_table
from bench.report_html import write_html
from bench.stats import upper_bound
from plant_sim.faults import PARAMETER_FAULTS

ISOLATED_SHARE = 0.9          # the detectability threshold: isolated in 90 % of runs


def _rate(k: int, n: int) -> str:
    return f"{k}/{n} (≤ {100 * upper_bound(k, n):.1f} %)" if n else "-"


def _s(x) -> str:
    return f"{x:.2f} s" if x is not None else "never"


def fault_size(fault: str, magnitude: float) -> float:
    """How far from healthy: |1 - factor| for a parameter fault, |offset| for a sensor."""
    return abs(1.0 - magnitude) if fault in PARAMETER_FAULTS else abs(magnitude)


def _sweep(r: dict) -> bool:
    """A row of a magnitude sweep (detectability), not an envelope draw with a fault."""
    return "magnitude" in r["draw"] and "index" not in r["draw"]


def _by(rows, *keys):
    out: dict = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return dict(sorted(out.items(), key=lambda kv: tuple(str(x) for x in kv[0])))


def rates_section(rows: list[dict]) -> list[str]:
    out = ["## False alarms and wrong DTCs", "",
           "False alarm: a fault-free run with any alarm. Wrong DTC: a run that confirms a "
           "DTC for a fault other than the injected one (any fault DTC in a fault-free run). "
           "Bounds: one-sided 95 % Clopper-Pearson.", "",
           "| study | system | fault-free runs with a false alarm | fault runs with an alarm "
           "before the fault | runs with a wrong DTC |", "| --- | --- | --- | --- | --- |"]
    for (study, system), rs in _by(rows, "study", "system").items():
        ff = [r for r in rs if r["fault"] is None]
        fr = [r for r in rs if r["fault"] is not None]
        out.append(f"| {study} | {system} | {_rate(sum(r['false_alarm'] for r in ff), len(ff))} | "
                   f"{_rate(sum(r['false_alarm'] for r in fr), len(fr))} | "
                   f"{_rate(sum(bool(r['wrong_dtcs']) for r in rs), len(rs))} |")
    wrong = [r for r in rows if r["wrong_dtcs"]]
    out += ["", f"Every wrong DTC ({len(wrong)} runs):" if wrong else "No run confirmed a wrong DTC.", ""]
    for r in wrong:
        dtcs = ", ".join(f"{w['dtc']} at {w['time_s']:.2f} s" for w in r["wrong_dtcs"])
        out.append(f"- {r['study']}, system {r['system']}, {r['scenario']} seed {r['seed']} "
                   f"(fault {r['fault'] or 'none'}{_draw(r)}): {dtcs}")
    return out + [""]


def _draw(r: dict) -> str:
    d = {k: v for k, v in r["draw"].items() if k != "mismatch_percent"}
    return (", " + ", ".join(f"{k} {v}" for k, v in d.items())) if d else ""


def delay_section(rows: list[dict], report_dir: Path | None = None) -> list[str]:
    """With ``report_dir``, also the CDF figures, written there."""
    faulty = [r for r in rows if r["fault"] is not None and "percent" not in r["draw"]]
    if not faulty:
        return []
    out = ["## Detection and isolation delays", "",
           "Per study, system and fault, over its runs: the share detected and isolated (the "
           "candidate set is the true fault from then to the end of the run), and the delay "
           "after the fault over all its runs (nearest rank; 'never' where the runs that "
           "never got there decide it): median, 90th percentile and worst.", "",
           "| study | system | fault | runs | detected | detection delay (median / p90 / worst) "
           "| isolated | isolation delay (median / p90 / worst) |",
           "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (study, system, fault), rs in _by(faulty, "study", "system", "fault").items():
        if _sweep(rs[0]):
            continue                           # detectability: its own section
        n = len(rs)
        nd, *d = distribution(rs, "detection_time_s")
        ni, *i = distribution(rs, "isolation_time_s")
        out.append(f"| {study} | {system} | {fault} | {n} | {nd / n:.0%} | "
                   f"{' / '.join(map(_s, d))} | {ni / n:.0%} | {' / '.join(map(_s, i))} |")
    out.append("")
    if report_dir is None:
        return out
    from bench.figures import plot_delay_cdfs
    for (study, system), rs in _by(faulty, "study", "system").items():
        if _sweep(rs[0]):
            continue
        name = f"cdf_{study}_system{system}.png"
        plot_delay_cdfs({f: (delays(g, "detection_time_s"), delays(g, "isolation_time_s"), len(g))
                         for (f,), g in _by(rs, "fault").items()},
                        report_dir / name, f"{study}, System {system}")
        out.append(f"![delays, {study}, System {system}]({name})")
    return out + [""]


def detectability_section(rows: list[dict], report_dir: Path | None = None) -> list[str]:
    """With ``report_dir``, also the figure, written there."""
    sweep = [r for r in rows if _sweep(r)]
    if not sweep:
        return []
    out = ["## Detectability and isolability over fault magnitude", "",
           f"Share of runs detected / isolated (to the end of the run) at each magnitude; the "
           f"smallest fault isolated in at least {ISOLATED_SHARE:.0%} of the runs at that "
           "magnitude and at every larger one (with n runs a magnitude that needs "
           f"⌈{ISOLATED_SHARE:g} n⌉ of them). Size: |1 - factor| of a parameter fault, "
           "|offset| of a sensor.", ""]
    curves = {}
    for (study, system, fault), rs in _by(sweep, "study", "system", "fault").items():
        by_m = _by(rs, "fault_magnitude")
        pts = sorted(((fault_size(fault, m), m, sum(r["isolation_time_s"] is not None for r in g) / len(g),
                       sum(r["detection_time_s"] is not None for r in g) / len(g), len(g))
                      for (m,), g in by_m.items()), reverse=True)
        smallest = None
        for size, m, iso, _, _ in pts:           # from the largest fault down
            if iso < ISOLATED_SHARE:
                break
            smallest = m
        curves[(study, system, fault)] = pts
        cells = ", ".join(f"{m:g}: {det:.0%} / {iso:.0%}" for _, m, iso, det, _ in sorted(pts))
        n = pts[0][4]
        out.append(f"- {study}, System {system}, {fault} ({n} run{'s' if n != 1 else ''} "
                   f"each): detected / isolated {cells}; smallest isolated in ≥ "
                   f"{ISOLATED_SHARE:.0%}: {smallest if smallest is not None else 'none of these'}")
    if report_dir is None:
        return out + [""]
    from bench.figures import plot_detectability
    name = "detectability.png"
    plot_detectability(curves, report_dir / name)
    return out + ["", f"![detectability]({name})", ""]


def mismatch_section(rows: list[dict]) -> list[str]:
    mm = [r for r in rows if "percent" in r["draw"]]
    if not mm:
        return []
    out = ["## Model mismatch", "",
           "The plant's parameter off the ECU's model by the percentage, the calibration "
           "nominal; fault-free runs with a false alarm. Tolerated: the largest mismatch on "
           "each side with no false alarm there and at every smaller one.", "",
           "| study | system | parameter | false alarms by mismatch | tolerated |",
           "| --- | --- | --- | --- | --- |"]
    tagged = [{**r, "param": r["draw"]["parameter"], "pct": r["draw"]["percent"]}
              for r in mm if r["fault"] is None]
    for (study, system, key), rs in _by(tagged, "study", "system", "param").items():
        by_p = {p: g for (p,), g in _by(rs, "pct").items()}
        cells = ", ".join(f"{p:+g} %: {sum(r['false_alarm'] for r in g)}/{len(g)}"
                          for p, g in sorted(by_p.items()))
        tol = []
        for side in (-1, 1):
            tried = sorted((p for p in by_p if p * side > 0), key=abs)
            ok = None
            for p in tried:
                if any(r["false_alarm"] for r in by_p[p]):
                    break
                ok = p
            tol.append("not tried" if not tried else ("none" if ok is None else f"{ok:+g} %"))
        out.append(f"| {study} | {system} | {key} | {cells} | {' / '.join(tol)} |")
    return out + [""]


def tables_section(rows: list[dict]) -> list[str]:
    """The per-scenario tables beside the spec, for the studies that run scenario files as
    they are (no magnitude, mismatch or envelope draws)."""
    out = []
    plain = [r for r in rows if not ({"magnitude", "percent", "index"} & set(r["draw"]))]
    for (study,), rs in _by(plain, "study").items():
        for system in sorted({r["system"] for r in rs}):
            out += [f"## {study}: System {system}", ""] + system_table(rs, system)
            out += ["", activation(rs, system), ""]
    return out


def applicable(rows: list[dict]) -> list[dict]:
    """The rows of systems run on a vehicle they apply to (rows from before vehicles had
    concepts count as applicable)."""
    return [r for r in rows if r.get("applicable", True)]


def write_report(rows: list[dict], failures: list[dict], report_dir: Path,
                 calibration_seeds: list[int]) -> None:
    skipped = [r for r in rows if not r.get("applicable", True)]
    rows = applicable(rows)
    seeds = sorted({r["seed"] for r in rows})
    head = ["# Evaluation of the diagnosis systems", "",
            f"{len(rows)} runs in {len({r['job'] for r in rows})} plant runs; studies: "
            + ", ".join(sorted({r['study'] for r in rows})) + ".",
            f"Evaluation seeds: {_ranges(seeds)}. Calibration seeds (the thresholds' source): "
            f"{_ranges(calibration_seeds) or 'unknown'}; they do not overlap.", ""]
    if failures:
        head += [f"**{len(failures)} plant runs failed** and are not in the figures:", ""]
        head += [f"- {f['study']}, {f['scenario']} seed {f['seed']}, systems {f['systems']}: "
                 f"{f['error']}" for f in failures] + [""]
    if skipped:
        pairs = sorted({(r["system"], r["vehicle"], r["concept"]) for r in skipped})
        head += [f"Not applicable, not run ({len(skipped)} rows): "
                 + "; ".join(f"system {s} on {v} ({c})" for s, v, c in pairs)
                 + " (ecu_diag/pairing.py).", ""]
    md = (head + rates_section(rows) + delay_section(rows, report_dir)
          + detectability_section(rows, report_dir) + mismatch_section(rows)
          + run_figures_section(report_dir) + tables_section(rows))
    text = "\n".join(md) + "\n"
    (report_dir / "report.md").write_text(text)
    write_html(text, report_dir, "Evaluation of the diagnosis systems")


def run_figures_section(report_dir: Path) -> list[str]:
    """The figures of single runs (evaluate --figures) in the folder, by name."""
    runs = sorted(p.name for p in report_dir.glob("*_system*_*.png"))
    if not runs:
        return []
    out = ["## Runs", "", "Each scenario's first run (`--figures`): candidates with the "
           "injected fault marked, residuals, T/J against the threshold, valid flags, and the "
           "fault, detection, isolation and DTC times.", ""]
    return out + [f"![{name[:-4]}]({name})" for name in runs] + [""]


def _ranges(xs: list[int]) -> str:
    out, i = [], 0
    while i < len(xs):
        j = i
        while j + 1 < len(xs) and xs[j + 1] == xs[j] + 1:
            j += 1
        out.append(f"{xs[i]}" if i == j else f"{xs[i]}-{xs[j]}")
        i = j + 1
    return ", ".join(out)
