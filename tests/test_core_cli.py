"""The ECU's --core as a user runs it: ``ecu-diag evaluate --core c|c-float`` gives the rows
the Python core gives, a calibration other than the shipped one gets C libraries of its
own (built once, with its numbers), and a core that cannot be built is one line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from corelib import DT, SIGNAL_BIT, make
from ecu_diag.calibration import DEFAULT, load_calibration
from ecu_diag import cli
from ecu_diag.core import library
from ecu_diag.systems import create

SCENARIO = ('name = "short_pe"\ncycle = "ftp75"\nduration_s = 90\nseed = 7\n[[faults]]\n'
            'name = "f_pe"\nstart_s = 40.0\nmagnitude = 0.5\n')


def _evaluate(tmp_path, core: str) -> list[dict]:
    (tmp_path / "short.toml").write_text(SCENARIO)
    out = tmp_path / core
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "evaluate", "--scenarios",
                        str(tmp_path / "short.toml"), "--systems", "1", "2", "3", "--seeds", "11",
                        "--report", str(out), "--core", core, "--workers", "1"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    return json.loads((out / "report.json").read_text())


@pytest.mark.slow
def test_evaluate_on_the_c_core_gives_the_pythons_rows(tmp_path):
    python = _evaluate(tmp_path, "python")
    # what the run is for: System 1 isolates the fault in 50 s, the others keep it a candidate
    assert python[0]["final_candidates"] == ["f_pe"]
    assert all("f_pe" in r["final_candidates"] for r in python)
    for core in ("c", "c-float"):
        rows = _evaluate(tmp_path, core)
        assert [r["core"] for r in rows] == [core] * 3
        assert [{k: v for k, v in r.items() if k not in ("core", "job")} for r in rows] == \
            [{k: v for k, v in r.items() if k not in ("core", "job")} for r in python]
        assert {r["job"] for r in rows}.isdisjoint({r["job"] for r in python})   # rows not shared


@pytest.mark.slow
def test_another_calibration_gets_libraries_built_with_its_numbers():
    cal = load_calibration()
    nominal = {**cal, "system2": {**cal["system2"], "robust": False}}
    shipped = library.core_for(cal)
    core = library.core_for(nominal)
    assert shipped.calibration.system2.common.robust and not core.calibration.system2.common.robust
    assert core.calibration.system2.common.n_exoneration == 0
    c2, py = library.diagnoser(2, nominal, "c"), create(2, nominal, SIGNAL_BIT, DT)
    assert not c2.robust and c2.J == py.J and c2.J != create(2, cal, SIGNAL_BIT, DT).J
    assert library.core_for(nominal) is core                          # built and loaded once


def test_a_core_that_cannot_be_built_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(library, "ROOT", tmp_path)                    # no Makefile there
    monkeypatch.setattr(library, "LIBRARIES", tmp_path / "out")       # nothing built yet
    cal = tmp_path / "calibration.toml"
    cal.write_text(DEFAULT.read_text().replace("robust = true", "robust = false", 1))
    log = tmp_path / "empty.log"
    log.write_text("")
    assert cli.main(["replay", str(log), "--system", "1", "--core", "c",
                     "--calibration", str(cal)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Makefile" in err[0], err


def test_an_unknown_core_is_a_usage_error():
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", "x.log", "--system", "1",
                        "--core", "fortran"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "invalid choice: 'fortran'" in p.stderr


@pytest.fixture(autouse=True, scope="module")
def _built():
    make("core")


@pytest.mark.slow
def test_the_equivalence_tool_compares_the_three_cores_tick_for_tick(tmp_path):
    """bench/equivalence.py's comparison on a 60 s f_pe run: the double build is the
    Python bit for bit, the float build takes the same decisions."""
    from bench.equivalence import compare_job, summary
    from bench.plan import Study, expand
    (tmp_path / "s.toml").write_text(SCENARIO.replace("duration_s = 90", "duration_s = 60"))
    (job,) = expand(Study("t", [1, 3], [tmp_path / "s.toml"], [2], figures=False), "x")
    rows = compare_job(job, load_calibration())["rows"]
    assert [r["system"] for r in rows] == [1, 3]
    for r in rows:
        assert r["ticks"] == 4801 and r["double_max_rel"] == 0.0
        assert r["double_same_ticks"] and r["double_same_dtcs"] and r["float_same_dtcs"]
        assert r["float_same_final"] and r["float_onset_missing"] == 0 and r["float_onsets"]
    s1 = summary(rows)[0]
    assert s1["runs"] == 1 and s1["onset_diffs"] == {"0": len(rows[0]["float_onsets"])}


def test_a_failed_build_says_why_in_its_own_words_not_makes():
    p = subprocess.CompletedProcess(["make"], 2, "gcc not found: apt-get install gcc\n",
                                    "make: *** [Makefile:41: out/core/libcore_double.so] Error 1\n")
    assert library._error(p) == "gcc not found: apt-get install gcc"
    assert library._error(subprocess.CompletedProcess(["make"], 2, "", "make: *** x\n")) == \
        "make exited with status 2"
