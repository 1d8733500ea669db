"""plant-sim as a user runs it: files written, clear one-line errors, no tracebacks."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent


def plant_sim(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "plant_sim", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_run_cycle_writes_csv_summary_and_plot(tmp_path):
    out, summ, fig = tmp_path / "run.csv", tmp_path / "s.json", tmp_path / "run.png"
    p = plant_sim("run", "--cycle", "eudc", "--duration", "30", "--seed", "3",
                  "--out", str(out), "--summary", str(summ), "--plot", str(fig))
    assert p.returncode == 0, p.stderr
    assert "l/100 km" in p.stdout and "energy balance" in p.stdout
    s = json.loads(summ.read_text())
    for key in ("cycle", "sim_time_s", "distance_km", "fuel_l_per_100km", "rms_speed_error_kmh",
                "max_speed_error_kmh", "final_soc", "min_soc", "max_soc", "wall_time_s",
                "realtime_factor"):
        assert key in s, key
    assert s["cycle"] == "eudc" and s["sim_time_s"] == 30.0 and s["seed"] == 3
    assert s["command_wall_time_s"] >= s["wall_time_s"] > 0     # both measured, both named
    assert "s for the whole command" in p.stdout
    with out.open() as f:
        rows = list(csv.reader(f))
    assert len(rows) == 1 + 30 * 80 + 1
    assert {"time_s", "v", "T_ice", "w_gb", "w_gb_sens", "U_batt_a_sens"} <= set(rows[0])
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_run_scenario_file(tmp_path):
    summ = tmp_path / "s.json"
    p = plant_sim("run", "scenarios/example_hill.toml", "--summary", str(summ), "--quiet")
    assert p.returncode == 0, p.stderr
    assert p.stdout == ""
    s = json.loads(summ.read_text())
    assert s["scenario"] == "example_hill" and s["faults"][0]["name"] == "f_U_em_sens"


@pytest.mark.slow
@pytest.mark.parametrize("args, says", [
    (["run", "scenarios/nope.toml"], "no such scenario file"),
    (["run", "--cycle", "wltp"], "unknown cycle 'wltp'"),
    (["run", "scenarios/ftp75_batt_sc.toml", "--duration", "300"], "ends before fault f_batt_sc"),
    (["run", "--cycle", "eudc", "--summary", "no/such/dir/s.json"], "does not exist"),
])
def test_user_errors_give_one_line_and_exit_2(args, says):
    p = plant_sim(*args)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plant-sim: error:") and says in lines[0]


@pytest.mark.slow
def test_bad_scenario_file_error_names_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('cycle = "ftp75"\n[[faults]]\nname = "f_pe"\nstart_s = 2000\nmagnitude = 0.5\n')
    p = plant_sim("run", str(f))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert f"{f}: faults[0].start_s" in p.stderr


@pytest.mark.slow
@pytest.mark.parametrize("args", [["run"], ["run", "scenarios/eudc.toml", "--cycle", "eudc"],
                                  ["run", "--cycle", "eudc", "--duration", "-5"],
                                  ["run", "--cycle", "eudc", "--seed", "x"], ["fly"]])
def test_bad_command_lines_get_usage_and_exit_2(args):
    p = plant_sim(*args)
    assert p.returncode == 2 and "usage: plant-sim" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.slow
def test_signals_lists_names_and_units():
    p = plant_sim("signals")
    assert p.returncode == 0
    assert any(line.split()[:2] == ["w_gb_sens", "rad/s"] for line in p.stdout.splitlines())
