"""Run-time complexity of the diagnosis systems (spec 4.6.1): tests, scalar states and
the measured cost of one step, on the same recorded stream of ticks."""

from __future__ import annotations

import statistics
import time
from dataclasses import fields, is_dataclass

from bench.loop import decoded_ticks
from ecu_diag.calibration import load_calibration
from ecu_diag.systems import create
from plant_sim.scenario import build


def _count_scalars(x) -> int:
    """The scalars (floats, ints, bools) of a state record: its dataclass fields, through
    the records and lists they hold."""
    if is_dataclass(x) and not isinstance(x, type):
        return sum(_count_scalars(getattr(x, f.name)) for f in fields(x))
    if isinstance(x, (list, tuple)):
        return sum(_count_scalars(v) for v in x)
    if isinstance(x, (bool, int, float)):
        return 1
    raise TypeError(f"a state holds {type(x).__name__}: not a scalar, record or list")


def measure(systems=(1, 2, 3), seconds: float = 300.0) -> list[dict]:
    com, stream, _ = decoded_ticks(build("complexity", {"cycle": "ftp75", "seed": 1,
                                                      "duration_s": seconds}))
    cal = load_calibration()
    rows = []
    for n in systems:
        d = create(n, cal, com.signal_bit, cal["com"]["tick_period"])
        state = d.init_state()
        usable = com.all_messages
        costs = []
        for t in stream:
            t0 = time.perf_counter()
            d.step(state, t.values, usable)
            costs.append((time.perf_counter() - t0) * 1e6)
        costs.sort()
        rows.append({"system": n, "tests": d.n_tests, "states": _count_scalars(state) - 2 * d.n_tests
                     + sum(g < 1.0 for g in d.r_gain),      # r kept only where low-passed
                     "dynamic_tests": len(d.dynamic),
                     "step_us_p50": round(statistics.median(costs), 1),
                     "step_us_p99": round(costs[int(0.99 * len(costs))], 1)})
    return rows


if __name__ == "__main__":
    for row in measure():
        print(row)
