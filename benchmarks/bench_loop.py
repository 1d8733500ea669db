"""Benchmark: plant and ECU as two processes over the local hub (python-can-remote),
accelerated (or --realtime). Prints the realtime factor (the median of --repeat runs),
the plant's deadline misses in real-time mode, and what the ECU saw. Targets: >= 10x
real time accelerated over FTP75; 0 deadline misses > 5 ms in real time."""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from bench.closed_loop import ClosedLoop
from bench.docs import write_figures

REFUSALS = ("unknown_id", "bad_dlc", "bad_crc", "bad_counter", "out_of_range")


def run_once(plant_args: list[str]) -> tuple[float, dict, dict]:
    """One closed loop: (wall seconds, plant summary, ECU report)."""
    out = Path(tempfile.mkdtemp(prefix="bench-loop-"))
    with ClosedLoop(out, system=1, hub_log=False) as loop:
        loop.start_hub()
        ecu = loop.start_ecu(out / "ecu.json", idle_s=1.0)
        time.sleep(0.5)
        t0 = time.perf_counter()
        plant = loop.run_plant(plant_args, out / "plant.json")
        plant.wait()
        ecu.wait()
        wall = time.perf_counter() - t0 - 1.0          # less the ECU's idle wait
    return (wall, json.loads((out / "plant.json").read_text()),
            json.loads((out / "ecu.json").read_text()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--duration", type=float, help="simulated seconds (default: all of FTP75)")
    ap.add_argument("--repeat", type=int, default=1, help="runs (the median is quoted)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    args = ap.parse_args()
    plant_args = ["--cycle", "ftp75", "--quiet"]
    if args.duration:
        plant_args += ["--duration", str(args.duration)]
    if args.realtime:
        plant_args.append("--realtime")
    runs = [run_once(plant_args) for _ in range(args.repeat)]
    factors = [s["sim_time_s"] / wall for wall, s, _ in runs]
    wall, s, r = runs[-1]
    print(f"{s['sim_time_s']:.0f} s of FTP75, {s['frames_sent']} plant frames, "
          f"{'real time' if args.realtime else 'accelerated'}")
    print(f"wall {wall:.1f} s: {s['sim_time_s'] / wall:.1f}x real time (plant alone "
          f"{s['realtime_factor']:.1f}x while publishing)")
    if args.repeat > 1:
        print(f"median of {args.repeat} runs: {statistics.median(factors):.1f}x real time "
              f"({min(factors):.1f}..{max(factors):.1f})")
    if args.realtime:
        print(f"plant ticks more than 5 ms late: {s['deadline_misses_over_5ms']} "
              f"(worst {s['worst_lateness_ms']} ms)")
    h = r["health"]
    print(f"ECU: {r['ticks']} ticks, timeouts {h['timeouts']}, refused "
          f"{sum(h[k] for k in REFUSALS)}, watchdog events {len(h['watchdog_events'])}")
    figures = {"runs": args.repeat, "sim_s": s["sim_time_s"], "frames": s["frames_sent"],
               "plant_ticks": s["ticks"], "ecu_ticks": r["ticks"], "timeouts": h["timeouts"],
               "refused": sum(h[k] for k in REFUSALS),
               "watchdog_events": len(h["watchdog_events"])}
    if args.realtime:
        figures.update({"deadline_misses_over_5ms": s["deadline_misses_over_5ms"],
                        "worst_lateness_ms": s["worst_lateness_ms"],
                        "target": "0 ticks more than 5 ms late"})
    else:
        figures.update({"realtime_factor": round(statistics.median(factors), 2),
                        "realtime_factor_min": round(min(factors), 2),
                        "realtime_factor_max": round(max(factors), 2),
                        "target": "≥ 10× real time"})
    write_figures(args.json, "loop_realtime" if args.realtime else "loop", figures)


if __name__ == "__main__":
    main()
