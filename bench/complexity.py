"""Run-time complexity of the diagnosis systems (spec 4.6.1): tests, scalar states and
the measured cost of one step, on the same recorded stream of ticks."""

from __future__ import annotations

import statistics
import time

from ecu_diag.calibration import load_calibration
from ecu_diag.com import Com
from ecu_diag.systems import create
from plant_sim.publisher import Publisher
from plant_sim.scenario import build
from plant_sim.simulator import Simulator
from truckbus.dbc import load_database


def _count_scalars(x) -> int:
    if isinstance(x, dict):
        return sum(_count_scalars(v) for v in x.values())
    if isinstance(x, list):
        return sum(_count_scalars(v) for v in x)
    return 1


def ticks(seconds: float = 300.0, seed: int = 1):
    db = load_database()
    sim = Simulator(build("complexity", {"cycle": "ftp75", "seed": seed, "duration_s": seconds}))
    pub = Publisher(db, sim.names, sim.sensors.names)
    com = Com(db, 3)
    out = []
    while not sim.done:
        k = sim.k
        row = sim.step()
        for f in pub.frames(k, row[0], row):
            out += com.receive(f)
    return db, com, out


def measure(systems=(1, 2, 3), seconds: float = 300.0) -> list[dict]:
    db, com, stream = ticks(seconds)
    cal = load_calibration()
    signal_message = {s.name: m.name for m in com.messages for s in m.signals}
    rows = []
    for n in systems:
        d = create(n, cal, signal_message, cal["com"]["tick_period"])
        state = d.init_state()
        usable = frozenset(com.names)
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
