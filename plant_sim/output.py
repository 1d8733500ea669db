"""Run files: every tick, every signal, true and measured, as CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from plant_sim.simulator import RunResult


def write_csv(r: RunResult, path: Path) -> None:
    np.savetxt(path, r.data, delimiter=",", header=",".join(r.names), comments="",
               fmt="%.9g")
