"""Evaluation at scale: rows written as jobs finish, an interrupted evaluation resumed
without losing or repeating a row, the same rows on a Dask cluster that loses a worker,
plans and their errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bench.evaluate import evaluate
from bench.plan import PlanError, expand, load_plan
from bench.runner import run_job

ROOT = Path(__file__).resolve().parent.parent
PLAN = """
[[study]]
name = "small"
systems = [1, 2, 3]
scenarios = ["sc"]
seeds = {{ first = 1, count = {count} }}
fault_time_s = [15.0, 45.0]
"""


def _plan(tmp_path: Path, count: int = 2, duration: float = 60.0) -> Path:
    sc = tmp_path / "sc"
    sc.mkdir()
    (sc / "ff.toml").write_text(f'cycle = "ftp75"\nduration_s = {duration}\n')
    (sc / "ki.toml").write_text(f'cycle = "ftp75"\nduration_s = {duration}\n[[faults]]\n'
                                'name = "f_em_ki"\nstart_s = 30.0\nmagnitude = 0.5\n')
    p = tmp_path / "plan.toml"
    p.write_text(PLAN.format(count=count))
    return p


def _rows(report: Path) -> list[dict]:
    return json.loads((report / "report.json").read_text())


def _cli(*args, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bench.cli", "evaluate", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """A whole evaluation here: 2 scenarios x 3 seeds x Systems 1, 2 and 3."""
    tmp = tmp_path_factory.mktemp("local")
    rows, failures = evaluate(load_plan(_plan(tmp, count=3)), tmp / "report", workers=2)
    return tmp, rows, failures


@pytest.mark.slow
def test_one_plant_run_serves_every_system(local):
    """Systems 1 and 2-3 differ only in the w_gb sensor's noise, which the plant never
    reads: one plant run a scenario and seed."""
    _, rows, failures = local
    assert not failures and len(rows) == 2 * 3 * 3
    jobs = {}
    for r in rows:
        jobs.setdefault(r["job"], set()).add(r["system"])
    assert sorted(map(sorted, jobs.values())) == [[1, 2, 3]] * 6


def test_fault_times_are_drawn_in_the_range_and_recorded_per_row(local):
    _, rows, _ = local
    times = {(r["seed"], r["fault_time_s"]) for r in rows if r["fault"]}
    assert len(times) == 3 and all(15.0 <= t <= 45.0 for _, t in times)
    for r in rows:
        if r["fault"]:
            assert r["draw"]["fault_time_s"] == r["fault_time_s"]
            assert r["scenario_table"]["faults"][0]["start_s"] == r["fault_time_s"]


def test_studies_with_the_same_draw_name_run_the_same_draws_and_fault_times(tmp_path):
    envelope = Path(__file__).resolve().parent.parent / "bench" / "data" / "envelope.toml"
    (tmp_path / "sc.toml").write_text('cycle = "ftp75"\n[[faults]]\nname = "f_pe"\n'
                                      'start_s = 30.0\nmagnitude = 0.5\n')
    study = ("[[study]]\nname = '{name}'\n{draw_name}systems = [1]\n")
    text = ""
    for name, draw_name in (("a", "d"), ("b", "d"), ("c", "")):
        dn = f"draw_name = '{draw_name}'\n" if draw_name else ""
        text += (study.format(name=name + "_env", draw_name=dn)
                 + f"envelope = '{envelope}'\ndraws = 3\n"
                 + study.format(name=name + "_times", draw_name=dn)
                 + "scenarios = ['sc.toml']\nseeds = {first = 1, count = 3}\nfault_time_s = [10, 1000]\n")
    (tmp_path / "plan.toml").write_text(text)
    jobs = {st.name: expand(st, "digest") for st in load_plan(tmp_path / "plan.toml")}

    def drawn(name):
        return [(j.scenario.get("cycle"), j.scenario.get("faults"), j.scenario.get("vehicle"))
                for j in jobs[name]]
    assert drawn("a_env") == drawn("b_env") != drawn("c_env")
    assert drawn("a_times") == drawn("b_times") != drawn("c_times")
    assert {j.id for j in jobs["a_env"]}.isdisjoint(j.id for j in jobs["b_env"])


@pytest.mark.slow
def test_an_interrupted_evaluation_resumes_from_its_rows_and_ends_with_the_same_report(tmp_path):
    # runs long enough (300 s, a few seconds of work a job) that the kill after two rows
    # leaves work to resume
    plan = _plan(tmp_path, count=3, duration=300.0)
    rows, _ = evaluate(load_plan(plan), tmp_path / "uninterrupted", workers=2)
    report = tmp_path / "report"
    p = _cli("--plan", str(plan), "--report", str(report), "--workers", "1",
             start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((report / "rows").glob("*.json")) if
                                                  (report / "rows").is_dir() else []) < 2:
            time.sleep(0.05)
        os.killpg(p.pid, signal.SIGKILL)               # the evaluation and its pool
        p.wait(10)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    kept = list((report / "rows").glob("*.json"))
    assert 2 <= len(kept) < 6 and not (report / "report.json").exists()
    for f in kept:                                    # every kept file is whole
        assert json.loads(f.read_text())
    done_before = {f.name: f.stat().st_mtime_ns for f in kept}
    q = _cli("--plan", str(plan), "--report", str(report))
    out, err = q.communicate(timeout=300)
    assert q.returncode == 0, err
    assert "done, 0 failed" in err and "s left" in err          # the progress, piped
    for name, mtime in done_before.items():           # finished jobs were not run again
        assert (report / "rows" / name).stat().st_mtime_ns == mtime
    assert _rows(report) == rows


@pytest.mark.slow
def test_the_same_rows_on_a_dask_cluster_that_loses_a_worker(local, tmp_path):
    distributed = pytest.importorskip("distributed")
    tmp, rows, _ = local
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  silence_logs=50) as cluster, \
            distributed.Client(cluster) as client:
        pids = client.run(os.getpid)

        def kill_a_busy_worker():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not killed:
                for addr, tasks in client.processing().items():
                    if tasks and addr in pids:
                        time.sleep(0.3)               # into the job
                        os.kill(pids[addr], signal.SIGKILL)
                        killed.append(addr)
                        return
                time.sleep(0.02)

        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        try:
            got, failures = evaluate(load_plan(tmp / "plan.toml"), tmp_path / "report",
                                     scheduler=cluster.scheduler_address)
        finally:
            killer.join()
    assert killed, "no worker was busy to kill"
    assert not failures
    assert got == rows                                # nothing lost, nothing twice, the same
    assert len({(r["job"], r["system"]) for r in got}) == len(got)


def _flaky(job, calibration):
    """run_job, but every run of seed 2 fails (pickled by name into the pool's workers)."""
    if job.scenario["seed"] == 2:
        raise RuntimeError("the rig lost power")
    return run_job(job, calibration)


@pytest.mark.slow
def test_a_failing_run_is_reported_and_run_again_next_time(local, tmp_path, monkeypatch):
    import bench.runner
    tmp, rows, _ = local
    real = bench.runner.run_job
    monkeypatch.setattr(bench.runner, "run_job", _flaky)     # the pool takes it by name
    got, failures = evaluate(load_plan(tmp / "plan.toml"), tmp_path / "report")
    assert len(failures) == 2 and all("the rig lost power" in f["error"] for f in failures)
    assert got == [r for r in rows if r["seed"] != 2]
    assert "2 plant runs failed" in (tmp_path / "report" / "report.md").read_text()
    monkeypatch.setattr(bench.runner, "run_job", real)
    again, failures = evaluate(load_plan(tmp / "plan.toml"), tmp_path / "report")
    assert not failures and again == rows


def test_calibration_seeds_are_refused_for_evaluation(tmp_path):
    plan = _plan(tmp_path)
    plan.write_text(plan.read_text().replace("first = 1", "first = 1001"))
    with pytest.raises(PlanError, match=r"seeds \[1001, 1002\] are the calibration's"):
        evaluate(load_plan(plan), tmp_path / "report")


@pytest.mark.slow
@pytest.mark.parametrize("text, where", [
    ("[[study]]\nname = 'a'\nsystems = [4]\nscenarios = ['sc']\nseeds = {first = 1, count = 1}\n",
     "study 'a'.systems"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['nowhere']\nseeds = {first = 1, count = 1}\n",
     "study 'a'.scenarios"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc']\nseeds = [1, 2]\n", "study 'a'.seeds"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc']\nseeds = {first = 1, count = 1}\n"
     "mismatch_percent = {'chassis.wings' = [5]}\n", "mismatch_percent.chassis.wings"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc']\nseeds = {first = 1, count = 1}\n"
     "magnitudes = {f_em_ki = [0.5]}\nfault_time_s = [1, 2]\n", "give at most one of"),
    ("[[study]]\nname = 'a'\nsytems = [1]\n", "study[0].sytems: unknown key"),
    ("[[study]]\nname = 'a'\nsystems = [[1]]\n", "study 'a'.systems"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nenvelope = 5\ndraws = 2\n", "study 'a'.envelope"),
    ("[[study]]\nname = 'a'\nsystems = [1]\ndraws = 2\n", "envelope and draws go together"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc']\nseeds = {first = 1, count = 1}\n"
     "figures = 'yes'\n", "study 'a'.figures"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc']\nseeds = {first = 1, count = 1}\n"
     "diagnosis = 'strong'\n", "study 'a'.diagnosis: expected one of 'nominal', 'robust', 'road'"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc']\nseeds = {first = 1, count = 1}\n"
     "draw_name = 3\n", "study 'a'.draw_name: expected a name"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc']\nseeds = {first = 1, count = 1}\n"
     "magnitudes = {f_em_kj = [0.5]}\n", "magnitudes.f_em_kj: no scenario of the study"),
    ("[[study]]\nname = 'a'\nsystems = [1]\nscenarios = ['sc', 'sc/ff.toml']\n"
     "seeds = {first = 1, count = 1}\n", "is planned twice"),
])
def test_a_bad_plan_gets_one_line_naming_the_key(tmp_path, text, where):
    _plan(tmp_path)
    (tmp_path / "plan.toml").write_text(text)
    p = _cli("--plan", str(tmp_path / "plan.toml"), "--report", str(tmp_path / "r"))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2
    assert err.count("\n") == 1 and where in err and "Traceback" not in err


@pytest.mark.slow
def test_restart_with_a_bad_plan_keeps_the_rows(local, tmp_path):
    tmp, _, _ = local
    report = tmp / "report"
    before = sorted(p.name for p in (report / "rows").glob("*.json"))
    bad = tmp_path / "bad.toml"
    bad.write_text((tmp / "plan.toml").read_text().replace('"sc"', '"nowhere"'))
    p = _cli("--plan", str(bad), "--report", str(report), "--restart")
    _, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "nowhere" in err
    assert sorted(p.name for p in (report / "rows").glob("*.json")) == before


@pytest.mark.slow
def test_report_rebuilds_the_report_from_the_rows(local):
    tmp, rows, _ = local
    report = tmp / "report"
    (report / "report.json").unlink()
    p = subprocess.run([sys.executable, "-m", "bench.cli", "report", str(report)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert _rows(report) == rows
    md = (report / "report.md").read_text()
    assert "## False alarms and wrong DTCs" in md and "## Detection and isolation delays" in md


def test_report_html_holds_the_tables_and_figures_for_offline_reading(local):
    import re
    tmp, _, _ = local
    page = (tmp / "report" / "report.html").read_text()
    assert "<table>" in page and "Detection and isolation delays" in page
    images = re.findall(r'<img[^>]*src="([^"]*)"', page)
    assert images and all(src.startswith("data:image/png;base64,") for src in images)
    assert not re.search(r'(src|href)="(https?:)?//', page)        # nothing from the network
