"""Shared runs: whole cycles are simulated once per test session; the C core's host
libraries, brought up to date by ``make core`` once per module that needs them."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from plant_sim.scenario import build, from_cycle
from plant_sim.simulator import RunResult, Simulator


def run(raw: dict) -> RunResult:
    return Simulator(build("test", raw)).run()


@pytest.fixture(scope="session")
def ftp75_run() -> RunResult:
    return Simulator(from_cycle("ftp75", seed=1)).run()


@pytest.fixture(scope="session")
def eudc_run() -> RunResult:
    return Simulator(from_cycle("eudc", seed=1)).run()


@pytest.fixture(scope="module")
def cores():
    """The C core's double and float host libraries (ecu_diag.core.binding.Core)."""
    from ecu_diag.core.binding import Core
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    p = subprocess.run(["make", "--no-print-directory", "-s", "core"],
                       cwd=Path(__file__).parent.parent, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    return {n: Core(n) for n in ("double", "float")}
