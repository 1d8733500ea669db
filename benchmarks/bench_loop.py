"""Benchmark: plant and ECU as two processes over the local hub (python-can-remote),
accelerated (or --realtime). Prints the realtime factor, the plant's deadline misses in
real-time mode, and what the ECU saw. Targets (issue 3): >= 10x real time accelerated
over FTP75; 0 deadline misses > 5 ms in real time."""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from bench.closed_loop import ClosedLoop


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--duration", type=float, help="simulated seconds (default: all of FTP75)")
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp(prefix="bench-loop-"))
    plant_args = ["--cycle", "ftp75", "--quiet"]
    if args.duration:
        plant_args += ["--duration", str(args.duration)]
    if args.realtime:
        plant_args.append("--realtime")
    with ClosedLoop(out, system=1, hub_log=False) as loop:
        loop.start_hub()
        ecu = loop.start_ecu(out / "ecu.json", idle_s=1.0)
        time.sleep(0.5)
        t0 = time.perf_counter()
        plant = loop.run_plant(plant_args, out / "plant.json")
        plant.wait()
        ecu.wait()
        wall = time.perf_counter() - t0 - 1.0          # less the ECU's idle wait
    s = json.loads((out / "plant.json").read_text())
    r = json.loads((out / "ecu.json").read_text())
    print(f"{s['sim_time_s']:.0f} s of FTP75, {s['frames_sent']} plant frames, "
          f"{'real time' if args.realtime else 'accelerated'}")
    print(f"wall {wall:.1f} s: {s['sim_time_s'] / wall:.1f}x real time (plant alone "
          f"{s['realtime_factor']:.1f}x while publishing)")
    if args.realtime:
        print(f"plant ticks more than 5 ms late: {s['deadline_misses_over_5ms']} "
              f"(worst {s['worst_lateness_ms']} ms)")
    h = r["health"]
    print(f"ECU: {r['ticks']} ticks, timeouts {h['timeouts']}, refused "
          f"{sum(h[k] for k in ('unknown_id', 'bad_dlc', 'bad_crc', 'bad_counter', 'out_of_range'))}, "
          f"watchdog events {len(h['watchdog_events'])}")


if __name__ == "__main__":
    main()
