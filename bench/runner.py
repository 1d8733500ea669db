"""Run an evaluation's jobs on this machine or a Dask cluster, keeping every finished row.

Each job's rows are written to ``rows/<job id>.json`` in the report folder as soon as it
finishes, atomically (a temporary file, fsynced, then renamed), so an evaluation that is
interrupted (Ctrl-C, kill, a lost machine) resumes from the rows it has: a job whose file
is there is not run again. Jobs run in a process pool here, or with ``scheduler`` on a
running dask.distributed cluster, which runs a job again elsewhere when the worker that
had it dies. Either way the rows are the same: a job's result depends only on the job.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import tempfile
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from bench.plan import Job
from bench.summary import summarize


def job_calibration(job: Job, calibration: dict) -> dict:
    """The calibration a job's ECUs run: the study's diagnosis for every system of the
    job (nominal: the spec's tests; robust; road: robust with the road on board, where a
    system has a [systemN.road]), else the calibration's own."""
    if job.diagnosis is None:
        return calibration

    def system(sc: dict) -> dict:
        out = {**sc, "robust": job.diagnosis != "nominal"}
        if "road" in sc:
            out["road"] = {**sc["road"], "enabled": job.diagnosis == "road"}
        return out
    return {**calibration, **{f"system{s}": system(calibration[f"system{s}"]) for s in job.systems}}


def run_job(job: Job, calibration: dict) -> dict:
    """One plant run, every system of the job that applies to its vehicle on it:
    {"rows": [...], "traces": {...}}, the traces only of a job that draws figures. A
    system that does not apply to the vehicle's concept (ecu_diag.pairing) gets a row
    marked ``"applicable": false`` and no run."""
    from bench.loop import run_batch, run_shared
    from ecu_diag.pairing import applies
    sc = job.build()
    calibration = job_calibration(job, calibration)
    concept = sc.parameters()["concept"]["model"]
    on = tuple(s for s in job.systems if applies(calibration, s, concept))
    if not on:
        traces = {}
    elif job.core == "python":                # the reference, tick by tick
        traces = run_shared(sc, on, calibration, job.noise_of, job.core)
    else:                                     # a call of the C a system over the whole run
        traces = run_batch(sc, on, calibration, job.noise_of, job.core, traces=job.figure)
    rows = []
    for s in job.systems:
        common = {"study": job.study, "job": job.id, "draw": job.draw, "core": job.core,
                  "robust": bool(calibration[f"system{s}"].get("robust", False)),
                  "road": bool(calibration[f"system{s}"].get("road", {}).get("enabled", False)),
                  "vehicle": sc.vehicle_file or "truck", "concept": concept,
                  "applicable": s in on, "scenario_table": job.scenario}
        if s in on:
            rows.append({**common, **summarize(traces[s], sc, s)})
        else:
            rows.append({**common, "system": s, "scenario": sc.name, "seed": sc.seed,
                         "fault": sc.faults[0].name if sc.faults else None})
    return {"rows": rows, "traces": traces if job.figure else {}}


def _write_atomic(path: Path, text: str) -> None:
    """``text`` into ``path`` whole or not at all, also across a power loss: a temporary
    file, fsynced, renamed, and the folder fsynced."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    folder = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(folder)
    finally:
        os.close(folder)


def done_rows(rows_dir: Path, jobs: list[Job]) -> dict[str, list[dict]]:
    """The rows of the jobs already finished in ``rows_dir`` (by job id)."""
    out = {}
    for j in jobs:
        p = rows_dir / f"{j.id}.json"
        if p.is_file():
            try:
                out[j.id] = json.loads(p.read_text())
            except (json.JSONDecodeError, UnicodeDecodeError):   # not ours: run it again
                p.unlink()
    return out


class Progress:
    """Runs done and failed, and the time left at the pace so far, on one line."""

    def __init__(self, total: int, resumed: int, bar=None):
        self.total, self.done, self.failed = total, resumed, 0
        self.resumed = resumed
        self.t0 = time.perf_counter()
        self.bar = bar

    def step(self, ok: bool) -> None:
        if ok:
            self.done += 1
        else:
            self.failed += 1
        if self.bar:
            ran = self.done + self.failed - self.resumed
            elapsed = time.perf_counter() - self.t0
            left = elapsed / ran * (self.total - self.done - self.failed) if ran else 0.0
            self.bar(self.done + self.failed, self.total,
                     f"{self.done} done, {self.failed} failed, {left:.0f} s left")


def execute(jobs: list[Job], report_dir: Path, calibration: dict, workers: int = 2,
            scheduler: str | None = None, bar=None, on_traces=None,
            run=None) -> tuple[list[dict], list[dict]]:
    """Run the jobs not yet in ``report_dir/rows``; returns (rows of all jobs, failures).
    ``on_traces(job, traces, rows)`` gets the traces and rows of each job that draws
    figures. ``run(job,
    calibration)`` computes a job's {"rows", "traces"} (by default run_job, an evaluation's)."""
    run = run or run_job
    rows_dir = report_dir / "rows"
    rows_dir.mkdir(parents=True, exist_ok=True)
    have = done_rows(rows_dir, jobs)
    todo = [j for j in jobs if j.id not in have]
    progress = Progress(len(jobs), len(have), bar)
    failures: list[dict] = []
    _write_atomic(report_dir / "failures.json", "[]\n")

    def finished(job: Job, result: dict | None, error: str | None) -> None:
        if error is not None:
            failures.append({"job": job.id, "study": job.study, "scenario": job.scenario.get("name"),
                             "seed": job.scenario.get("seed"), "systems": job.systems, "error": error})
            _write_atomic(report_dir / "failures.json", json.dumps(failures, indent=1) + "\n")
            progress.step(False)
            return
        if result["traces"] and on_traces:    # before the rows: a resumed job draws them again
            try:
                on_traces(job, result["traces"], result["rows"])
            except Exception as exc:          # a figure lost is no reason to lose the run
                print(f"figures of {job.scenario.get('name')} seed {job.scenario.get('seed')}: "
                      f"{type(exc).__name__}: {exc}", file=sys.stderr)
        _write_atomic(rows_dir / f"{job.id}.json", json.dumps(result["rows"], indent=1) + "\n")
        have[job.id] = result["rows"]
        progress.step(True)

    if todo and scheduler:
        _on_dask(todo, calibration, scheduler, finished, run)
    elif todo:
        _on_pool(todo, calibration, workers, finished, run)
    rows = [r for j in jobs if j.id in have for r in have[j.id]]
    return rows, failures


def _on_pool(todo: list[Job], calibration: dict, workers: int, finished, run) -> None:
    # workers start afresh and import only what a run needs, not what this process holds
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    pending = {pool.submit(run, j, calibration): j for j in todo}
    try:
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                job = pending.pop(f)
                exc = f.exception()
                finished(job, None if exc else f.result(),
                         f"{type(exc).__name__}: {exc}" if exc else None)
    except BaseException:                     # Ctrl-C: keep what is done, wait for nothing
        processes = list((pool._processes or {}).values())   # noqa: SLF001 - no public handle
        pool.shutdown(wait=False, cancel_futures=True)
        for p in processes:
            p.terminate()
        raise
    pool.shutdown()


def _on_dask(todo: list[Job], calibration: dict, scheduler: str, finished, run) -> None:
    """A worker that dies takes its jobs to another (the scheduler's allowed failures); a
    job that raises is not run again, since it would raise again."""
    from distributed import Client, as_completed
    with Client(scheduler, timeout="20s") as client:
        cal = client.scatter(calibration, broadcast=True)
        futures = {client.submit(run, j, cal, key=f"truck-job-{j.id}", retries=0): j
                   for j in todo}
        try:
            for f in as_completed(futures):
                job = futures[f]
                if f.status == "finished":
                    finished(job, f.result(), None)
                elif f.status == "cancelled":
                    finished(job, None, "cancelled on the cluster")
                else:
                    exc = f.exception()
                    finished(job, None, f"{type(exc).__name__}: {exc}")
        except BaseException:
            client.cancel(list(futures))
            raise
