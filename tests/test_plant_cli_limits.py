"""plant-sim at the edges of what it can do: options that need a bus, a cycle faster than
the truck, a run that drives no distance."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from plant_sim.scenario import ScenarioError, build, from_cycle, top_speed_mps

ROOT = Path(__file__).parent.parent


def plant_sim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "plant_sim", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


def _one_error_line(p: subprocess.CompletedProcess) -> str:
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plant-sim: error:"), lines
    return lines[0]


def test_realtime_without_a_bus_or_log_is_refused(tmp_path):
    summary = tmp_path / "s.json"
    line = _one_error_line(plant_sim("run", "--cycle", "eudc", "--duration", "1", "--realtime",
                                     "--quiet", "--summary", str(summary)))
    assert "--realtime" in line and "-i/-c" in line and "--log" in line
    assert not summary.exists()


@pytest.mark.slow
def test_cycle_faster_than_the_top_speed_is_refused_naming_line_and_top_speed(tmp_path):
    f = tmp_path / "fast.csv"
    f.write_text("time_s,speed_kmh\n0,0\n10,80\n20,1e9\n30,0\n")
    line = _one_error_line(plant_sim("run", "--cycle", str(f)))
    assert f"{f}:4: reference speed 1e+09 km/h" in line
    assert "top speed of 239.2 km/h" in line


# 32 cells at 8.70 V over k_a = 0.9 V s/rad: 309.3 rad/s, above the 2300 rpm governor
# (240.9 rad/s); in top gear 0.78 x 3.21 on 0.53775 m wheels
NOMINAL_KMH = 32 * 8.70 / 0.9 / (0.78 * 3.21) * 0.53775 * 3.6
GOVERNOR_KMH = 2300 * 3.141592653589793 / 30 / (0.78 * 3.21) * 0.53775 * 3.6


def test_top_speed_is_the_faster_machine_in_top_gear():
    assert top_speed_mps(from_cycle("eudc").parameters()) * 3.6 == pytest.approx(NOMINAL_KMH)
    # half the cells: the EM's no-load speed falls below the governor, which then decides
    half = build("half", {"cycle": "eudc", "vehicle": {"buffer": {"n_cells": 16}}})
    assert top_speed_mps(half.parameters()) * 3.6 == pytest.approx(GOVERNOR_KMH)


def test_top_speed_follows_the_scenarios_vehicle_overrides():
    # a final gear of 12 brings the top speed to 64 km/h, below EUDC's 120 km/h
    with pytest.raises(ScenarioError) as exc:
        build("slow.toml", {"cycle": "eudc", "vehicle": {"chassis": {"u_final": 12.0}}})
    assert str(exc.value).startswith("slow.toml: cycle: cycle eudc at ")
    assert f"top speed of {NOMINAL_KMH * 3.21 / 12:.1f} km/h" in str(exc.value)


@pytest.mark.parametrize("cycle", ["ftp75", "eudc"])
def test_builtin_cycles_are_within_the_top_speed(cycle):
    sc = from_cycle(cycle)
    assert sc.cycle.speed_mps.max() < top_speed_mps(sc.parameters())


def _strict_json(text: str):
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


@pytest.mark.slow
def test_run_without_distance_prints_fuel_not_applicable_and_writes_null(tmp_path):
    summary = tmp_path / "s.json"
    p = plant_sim("run", "--cycle", "ftp75", "--duration", "5", "--summary", str(summary))
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    assert "  fuel            not applicable (no distance driven)" in p.stdout.splitlines()[1]
    s = _strict_json(summary.read_text())
    assert s["distance_km"] == 0.0 and s["fuel_l_per_100km"] is None and s["fuel_kg"] > 0
    assert s["energy_MJ"]["relative_error"] is not None and s["realtime_factor"] > 0


@pytest.mark.parametrize("content, says", [
    (b"time_s,speed_kmh\n0,0\n10,\xe9\n", "not a UTF-8 text file"),
    (b"time_s,speed_kmh\n0,0\n" + b"1,\"" + b"9" * 200_000 + b"\"\n", ":3: field larger than field limit"),
    (b"time_s,speed_kmh\n0,0\n10000000,0\n", ":3: time_s 1e+07 beyond the longest run, 36000 s"),
    (b"time_s,speed_kmh\n0,0\n1000000000000,0\n", ":3: time_s 1e+12 beyond the longest run"),
    (b"time_s,speed_kmh,slope_percent\n0,0,0\n10,20,90\n", ":3: slope_percent 90 beyond +-30"),
    (b"time_s,speed_kmh,slope_percent\n0,0,-500\n10,20,0\n", ":2: slope_percent -500 beyond +-30"),
    (b"time_s,speed_kmh,slope_rad\n0,0,0.5\n10,20,0\n", ":2: slope_rad 0.5 beyond +-0.2915"),
])
def test_a_malformed_or_huge_cycle_csv_is_one_line_before_anything_is_allocated(tmp_path, content, says):
    """Before: UnicodeDecodeError, _csv.Error, a 268 GiB allocation, or a 90 % slope that ran."""
    f = tmp_path / "c.csv"
    f.write_bytes(content)
    line = _one_error_line(plant_sim("run", "--cycle", str(f), "--quiet"))
    assert says in line and str(f) in line


@pytest.mark.slow
def test_a_repeat_beyond_the_longest_run_and_deep_toml_are_one_line(tmp_path):
    """Before: MemoryError for repeat = 1000000, RecursionError for 5000 nested arrays."""
    many = tmp_path / "many.toml"
    many.write_text('cycle = "ftp75"\nrepeat = 1000000\n')
    line = _one_error_line(plant_sim("run", str(many), "--quiet"))
    assert "repeat: 1000000 x" in line and "beyond the longest run, 36000 s" in line
    deep = tmp_path / "deep.toml"
    deep.write_text('cycle = "ftp75"\nx = ' + "[" * 5000 + "]" * 5000 + "\n")
    line = _one_error_line(plant_sim("run", str(deep), "--quiet"))
    assert "deep.toml" in line and "nested too deep" in line
