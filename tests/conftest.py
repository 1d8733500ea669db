"""Shared runs: whole cycles are simulated once per test session."""

from __future__ import annotations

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
