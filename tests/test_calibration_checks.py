"""A calibration the ECU cannot run with is refused when it is loaded: one line naming
the file and the dotted key, exit 2, before anything runs."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from ecu_diag.calibration import DEFAULT

ROOT = Path(__file__).parent.parent
SHIPPED = DEFAULT.read_text()


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ecu_diag", *args], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)


@pytest.fixture(scope="module")
def plant_log(tmp_path_factory) -> Path:
    log = tmp_path_factory.mktemp("log") / "plant.log"
    subprocess.run([sys.executable, "-m", "plant_sim", "run", "--cycle", "eudc", "--duration", "2",
                    "--log", str(log), "--quiet"], check=True, timeout=120, cwd=ROOT)
    return log


def _edited(tmp_path: Path, pattern: str, replacement: str) -> Path:
    """A copy of the shipped calibration with the first match of ``pattern`` replaced."""
    text, n = re.subn(pattern, replacement, SHIPPED, count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    path = tmp_path / "my.toml"
    path.write_text(text)
    return path


def _table(name: str, key: str) -> str:
    """A pattern for ``key``'s line inside the table ``[name]``."""
    return rf"(?<=^\[{re.escape(name)}\]\n)((?:(?!\[).*\n)*?){key} = .*$"


CASES = [
    # (system to replay, pattern, replacement, what the one line says after the file name)
    (2, _table("system2.tests.T3", "J"), r"\1J = 0", "system2.tests.T3.J: must be > 0, got 0"),
    (2, r"^r_w = .*\n", "", "model.driveline.r_w: missing"),
    (1, _table("system1.tests.T2", "nu"), r"\1nu = [1.0, 2.0, 3.0, 4.0, 5.0]",
     "system1.tests.T2.nu: expected a number or 13 numbers (no gear, gears 1..12), got 5"),
    (1, _table("system1.tests.T4", "nu"), r"\1nu = -1.0", "system1.tests.T4.nu: must be >= 0, got -1.0"),
    (1, r"^tau_U = .*$", "tau_U = 0.0", "model.tau_U: must be > 0, got 0.0"),
    (3, r"^soc_derivative_tau_s = .*$", "soc_derivative_tau_s = -0.5",
     "system3.soc_derivative_tau_s: must be > 0, got -0.5"),
    (2, _table("system2", "reinit_tau_s"), r"\1reinit_tau_s = 0", "system2.reinit_tau_s: must be > 0, got 0"),
    (2, _table("system2", "alpha"), r"\1", "system2.alpha: missing"),
    (3, _table("system3.tests.T2", "faults"), r'\1faults = ["f_em_R", "f_U_em_sens"]',
     "system3.tests.T2.faults: f_U_em_sens is not a fault of system3"),
    (1, r"^timeout_ticks = .*$", "timeout_ticks = 2.5",
     "com.timeout_ticks: expected a whole number, got 2.5"),
    (1, r"^realtime_ratio = .*$", "realtime_ratio = -1.0",
     "com.realtime_ratio: must be > 0, got -1.0"),
    (1, r"^tick_period = .*$", "tick_period = 0", "com.tick_period: must be > 0, got 0"),
    (3, r"^J_em = .*$", 'J_em = "heavy"', "model.driveline.J_em: expected a number, got 'heavy'"),
    (2, r"^bore = .*$", "bore = 0.0", "model.engine.bore: must be > 0, got 0.0"),
    (1, r"^U_oc_table = .*$", "U_oc_table = [6.6, 8.7]",
     "model.U_oc_table: expected 11 numbers, one for each model.soc_table breakpoint, got 2"),
    (1, r"^soc_table = .*$", "soc_table = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.8, 1.0]",
     "model.soc_table[9]: breakpoints must increase, got 0.8 after 0.8"),
    (1, r"^\[dtc\.f_pe\]$", "[dtc.f_pe_renamed]", "dtc.f_pe: missing"),
    (1, r"^fmi = 13$", "fmi = 40", "dtc.f_em_ki.fmi: must be <= 31, got 40"),
    (1, r"^latch_alarms = true", "latch_alarms = 1", "system1.latch_alarms: expected true or false, got 1"),
]


@pytest.mark.slow
@pytest.mark.parametrize("system, pattern, replacement, says", CASES, ids=[c[3].split(":")[0] for c in CASES])
def test_replay_refuses_a_bad_calibration_with_one_line_naming_file_and_key(
        tmp_path, plant_log, system, pattern, replacement, says):
    cal = _edited(tmp_path, pattern, replacement)
    report = tmp_path / "report.json"
    p = _run("replay", str(plant_log), "--system", str(system), "--calibration", str(cal),
             "--report", str(report))
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"ecu-diag: error: {cal}: {says}"), lines
    assert p.stdout == "" and not report.exists()


@pytest.mark.slow
@pytest.mark.parametrize("system, other, nu, J, spec", [(2, 1, "nu", "J", True),
                                                      (1, 2, "nu_robust", "J_robust", False)])
def test_tests_without_nu_and_J_load_but_their_system_is_refused_until_calibrated(
        tmp_path, plant_log, system, other, nu, J, spec):
    """A system with the spec's tests (robust = false) needs nu and J; a robust one
    nu_robust and J_robust."""
    from ecu_diag.calibration import load_calibration

    cal = _edited(tmp_path, _table(f"system{system}.tests.T2", nu) + rf"\n{J} = .*$", r"\1")
    if spec:
        text = cal.read_text()
        at = text.index(f"[system{system}]")
        at = text.index("robust = true", at)
        cal.write_text(text[:at] + "robust = false" + text[at + len("robust = true"):])
    assert nu not in load_calibration(cal)[f"system{system}"]["tests"]["T2"]
    p = _run("replay", str(plant_log), "--system", str(system), "--calibration", str(cal))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert (f"system{system} tests T2 have no {nu} and {J}; run ecu-diag calibrate "
            f"--system {system}") in p.stderr
    assert _run("replay", str(plant_log), "--system", str(other), "--calibration", str(cal)).returncode == 0


@pytest.mark.slow
def test_evaluate_refuses_a_bad_calibration_before_any_run(tmp_path):
    cal = _edited(tmp_path, _table("system1.tests.T1", "J"), r"\1J = 0")
    report = tmp_path / "r"
    p = _run("evaluate", "--systems", "1", "--scenarios", "scenarios/paper/fault_free.toml",
             "--seeds", "1", "--report", str(report), "--calibration", str(cal))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert lines == [f"ecu-diag: error: {cal}: system1.tests.T1.J: must be > 0, got 0"]
    assert not report.exists()
