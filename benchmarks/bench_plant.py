"""Benchmark: a full FTP75 at 80 Hz with sensors and noise, single process.

Prints the median wall time and realtime factor over --repeat runs and the peak
resident memory of the process. Targets: >= 1000x real time, < 300 MB. The first run
includes loading the compiled plant (numba's cache, or compiling it once).
"""

from __future__ import annotations

import argparse
import resource
import statistics
import time
from pathlib import Path

from bench.docs import machine, write_figures
from plant_sim.scenario import from_cycle
from plant_sim.simulator import Simulator

TARGETS = {"realtime_factor": "≥ 1000× real time", "peak_rss_mb": "< 300 MB"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cycle", default="ftp75")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    args = ap.parse_args()
    walls, r = [], None
    for i in range(args.repeat):
        r = None                        # one run's result alive at a time
        sim = Simulator(from_cycle(args.cycle, seed=i + 1))
        t0 = time.perf_counter()
        r = sim.run()
        walls.append(time.perf_counter() - t0)
        print(f"run {i + 1}: {walls[-1]:.2f} s", flush=True)
    sim_s = float(r["time_s"][-1])
    med = statistics.median(walls)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    m = machine()
    print(f"machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}")
    print(f"{args.cycle}: {sim_s:.0f} s simulated, {len(r.data)} ticks, "
          f"{sim.substeps} sub-steps per tick")
    print(f"wall time: median {med:.2f} s (min {min(walls):.2f}, max {max(walls):.2f})")
    print(f"realtime factor: median {sim_s / med:.0f}x (target >= 1000x)")
    print(f"peak memory (max RSS): {peak_mb:.0f} MB (target < 300 MB)")
    write_figures(args.json, "plant", {
        "cycle": args.cycle, "runs": args.repeat, "sim_s": sim_s, "ticks": len(r.data),
        "substeps": sim.substeps, "wall_s_median": round(med, 3),
        "wall_s_min": round(min(walls), 3), "wall_s_max": round(max(walls), 3),
        "realtime_factor": round(sim_s / med, 1), "peak_rss_mb": round(peak_mb, 1),
        "targets": TARGETS})


if __name__ == "__main__":
    main()
