"""Benchmark: the ECU's cost per tick -- receive from a python-can bus, check, decode,
assemble, run the diagnoser slot, encode its frames -- p50 and p99 in microseconds.
With --core c or c-float, Com (check, decode, assemble) and the diagnosis run in the C
core. Target: p99 < 1 ms in CPython; with the C core (--core c), System 3 p99 <= 200 us."""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import can

from bench.docs import write_figures
from ecu_diag.calibration import load_calibration
from ecu_diag.core import CORES
from ecu_diag.core import library
from ecu_diag.ecu import Ecu
from plant_sim.publisher import Publisher
from plant_sim.scenario import from_cycle
from plant_sim.simulator import Simulator
from truckbus.dbc import load_database


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=300.0, help="simulated seconds of FTP75")
    ap.add_argument("--system", type=int, default=1, choices=(1, 2, 3))
    ap.add_argument("--core", choices=CORES, default="python", help="the diagnosis core")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    args = ap.parse_args()
    db = load_database()
    sim = Simulator(from_cycle("ftp75", seed=1, duration_s=args.seconds))
    pub = Publisher(db, sim.names, sim.sensors.names)
    ticks = []
    while not sim.done:
        k = sim.k
        row = sim.step()
        ticks.append(pub.frames(k, row[0], row))
    cal = load_calibration()
    ecu = Ecu(db, cal, args.system, diagnoser=library.diagnoser(args.system, cal, args.core),
              com=library.com(cal, args.core))
    costs = []
    with can.Bus(interface="virtual", channel="bench-ecu") as tx, \
         can.Bus(interface="virtual", channel="bench-ecu") as rx:
        for frames in ticks:
            for f in frames:
                tx.send(f)
            t0 = time.perf_counter()
            for _ in frames:
                for out in ecu.on_frame(rx.recv(1.0)):
                    rx.send(out)
            costs.append((time.perf_counter() - t0) * 1e6)
    costs.sort()
    p = lambda q: costs[min(len(costs) - 1, int(q * len(costs)))]   # noqa: E731
    target = "p99 <= 200 us" if args.core != "python" else "p99 < 1 ms"
    print(f"ECU system {args.system} ({ecu.diagnoser.n_tests} tests, {args.core} core), "
          f"{len(costs)} ticks")
    print(f"cost per tick: p50 {p(0.50):.0f} us, p99 {p(0.99):.0f} us, "
          f"max {costs[-1]:.0f} us, mean {statistics.mean(costs):.0f} us (target {target})")
    write_figures(args.json, "ecu", {
        "system": args.system, "core": args.core, "tests": ecu.diagnoser.n_tests,
        "sim_s": args.seconds,
        "ticks": len(costs), "p50_us": round(p(0.50), 1), "p99_us": round(p(0.99), 1),
        "max_us": round(costs[-1], 1), "mean_us": round(statistics.mean(costs), 1),
        "target": target})


if __name__ == "__main__":
    main()
