"""ecu-diag and plant-sim on a bus that is not there: one clear line, exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _run(module: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True,
                          timeout=60)


@pytest.mark.slow
@pytest.mark.parametrize("module, args, says", [
    ("ecu_diag", ["run", "--system", "1", "-i", "remote", "-c", "ws://127.0.0.1:1/"],
     "cannot open CAN interface remote channel ws://127.0.0.1:1/"),
    ("ecu_diag", ["run", "--system", "1", "-i", "nosuch", "-c", "x"], "Unknown interface type"),
    ("ecu_diag", ["replay", "/no/such.log", "--system", "1"], "no such log file"),
    ("ecu_diag", ["replay", "x.log", "--system", "1", "--dbc", "/no/truck.dbc"], "no such DBC file"),
    ("plant_sim", ["run", "--cycle", "eudc", "--duration", "1", "-i", "remote", "-c",
                   "ws://127.0.0.1:1/"], "cannot open CAN interface remote"),
])
def test_unreachable_bus_or_missing_file_gives_one_line_and_exit_2(module, args, says):
    p = _run(module, *args)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert says in p.stderr and len(p.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("args", [["run"], ["run", "--system", "4"], ["fly"]])
def test_bad_ecu_command_lines_get_usage(args):
    p = _run("ecu_diag", *args)
    assert p.returncode == 2 and "usage: ecu-diag" in p.stderr


def test_calibrate_writes_gear_tables_and_prints_their_range(tmp_path, monkeypatch, capsys):
    import shutil

    from ecu_diag import cli
    from ecu_diag.calibration import DEFAULT, load_calibration
    from bench import calibrate as cal_mod

    target = tmp_path / "calibration.toml"
    shutil.copy(str(DEFAULT), target)
    nu = [float(i) for i in range(13)]

    def fake_calibrate(system, seeds, path, show_progress=False, workers=2):
        values = {t: (nu, 99.0) for t in ("T1", "T2", "T3", "T4")}
        # the real writer, the runs left out; System 1 ships robust
        cal_mod.write(system, values, seeds, path, "robust")
        return values
    monkeypatch.setattr(cal_mod, "calibrate", fake_calibrate)
    before = load_calibration(target)["system1"]["tests"]["T2"]
    assert cli.main(["calibrate", "--system", "1", "--seeds", "3", "--calibration",
                     str(target)]) == 0
    assert "system 1 T2: nu_robust = 0..12 by gear, J = 99" in capsys.readouterr().out
    t2 = load_calibration(target)["system1"]["tests"]["T2"]
    assert t2["nu_robust"] == nu and t2["J_robust"] == 99.0
    assert t2["nu"] == before["nu"] and t2["J"] == before["J"]      # the spec's kept
    assert "design draws 3..3 of bench/data/envelope_narrow.toml (seeds 200003)" in target.read_text()
    # the last test's keys stay in its table, before the comment that opens the next one
    text = target.read_text()
    t4 = text[text.index("[system1.tests.T4]"):text.index("[system2]")]
    assert t4.index("J_robust = ") < t4.index("# Diagnosis system 2")


@pytest.mark.slow
def test_evaluate_with_a_missing_calibration_file_says_so_before_any_run(tmp_path):
    p = _run("ecu_diag", "evaluate", "--systems", "1", "--scenarios", "scenarios/paper/fault_free.toml",
             "--seeds", "1", "--report", str(tmp_path / "r"), "--calibration", "/no/such.toml")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert "/no/such.toml" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()
