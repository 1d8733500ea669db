"""Benchmark: a full FTP75 at 80 Hz with sensors and noise, single process.

Prints the median wall time and realtime factor over --repeat runs and the peak
resident memory of the process. Targets (issue 2): >= 100x real time, < 300 MB.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import time

from plant_sim.scenario import from_cycle
from plant_sim.simulator import Simulator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cycle", default="ftp75")
    args = ap.parse_args()
    walls = []
    for i in range(args.repeat):
        sim = Simulator(from_cycle(args.cycle, seed=i + 1))
        t0 = time.perf_counter()
        r = sim.run()
        walls.append(time.perf_counter() - t0)
        print(f"run {i + 1}: {walls[-1]:.2f} s", flush=True)
    sim_s = float(r["time_s"][-1])
    med = statistics.median(walls)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}")
    print(f"{args.cycle}: {sim_s:.0f} s simulated, {len(r.data)} ticks, "
          f"{sim.substeps} sub-steps per tick")
    print(f"wall time: median {med:.2f} s (min {min(walls):.2f}, max {max(walls):.2f})")
    print(f"realtime factor: median {sim_s / med:.0f}x (target >= 100x)")
    print(f"peak memory (max RSS): {peak_mb:.0f} MB (target < 300 MB)")


if __name__ == "__main__":
    main()
