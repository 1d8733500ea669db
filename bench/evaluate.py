"""Evaluate the diagnosis systems (spec 4.5): the jobs of an evaluation plan through the
real frame path, on this machine or a Dask cluster, then report.json, report.md
(bench.report) and figures like the spec's Figures 4.7-4.9. Each run gives one row
(bench.summary)."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

from ecu_diag.calibration import load_calibration, residual_units
from bench.plan import PlanError, check_jobs, expand
from bench.report import write_report
from bench.runner import execute, job_calibration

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
        from bench.figures import plot_trace        # matplotlib, only for runs with figures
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
