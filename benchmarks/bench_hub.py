"""Benchmark: the hub's memory with a client that connects and never reads, over one
accelerated FTP75 with the ECU on the bus. Prints the hub's RSS (start, peak, end), what
the hub said of the stalled client and the frames it dropped for it, and whether the ECU
still saw every tick.
Target: the hub's RSS stays bounded (peak within 50 MB of its start) and the ECU
diagnoses every tick."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench.closed_loop import ClosedLoop
from bench.docs import write_figures

SAMPLE_S = 0.25                  # RSS sampling period [s]
STALLED = ("import sys, time, can\n"      # a client that connects and never reads
           "bus = can.Bus(interface='remote', channel=sys.argv[1])\ntime.sleep(1e6)")


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for {pid}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, help="simulated seconds (default: all of FTP75)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp(prefix="bench-hub-"))
    plant_args = ["--cycle", "ftp75", "--quiet"]
    if args.duration:
        plant_args += ["--duration", str(args.duration)]
    samples: list[float] = []
    with ClosedLoop(out, system=1, hub_log=False) as loop:
        url = loop.start_hub(stderr=subprocess.PIPE)
        hub = loop.children[0]
        loop.children.append(subprocess.Popen([sys.executable, "-c", STALLED, url],
                                              stderr=subprocess.DEVNULL))
        ecu = loop.start_ecu(out / "ecu.json", idle_s=5.0)
        time.sleep(0.5)
        start = rss_mb(hub.pid)
        stop = threading.Event()

        def sample():
            while not stop.is_set():
                samples.append(rss_mb(hub.pid))
                time.sleep(SAMPLE_S)
        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        t0 = time.perf_counter()
        plant = loop.run_plant(plant_args, out / "plant.json")
        plant.wait()
        wall = time.perf_counter() - t0
        ecu.wait()
        stop.set()
        sampler.join()
        end = rss_mb(hub.pid)
        loop.stop_all()
        said = [ln for ln in hub.stderr.read().splitlines() if ln.startswith("hub")]
    plant_s = json.loads((out / "plant.json").read_text())
    ecu_r = json.loads((out / "ecu.json").read_text())
    ticks = round(plant_s["sim_time_s"] * 80) + 1
    figures = {"hub_rss_start_mb": round(start, 1), "hub_rss_peak_mb": round(max(samples), 1),
               "hub_rss_end_mb": round(end, 1), "plant_frames": plant_s["frames_sent"],
               "sim_time_s": plant_s["sim_time_s"], "wall_s": round(wall, 1),
               "ecu_ticks": ecu_r["ticks"], "ticks": ticks,
               "stalled_clients": sum(" stalled, " in ln for ln in said),
               "dropped_frames": int(re.search(r"(\d+) frames dropped", said[-1]).group(1)),
               "target": "peak within 50 MB of the start; every tick"}
    print(f"{plant_s['sim_time_s']:.0f} s of FTP75 accelerated, {plant_s['frames_sent']} plant "
          f"frames, {wall:.1f} s wall, one client that never reads")
    print(f"hub RSS: {start:.1f} MB at start, {max(samples):.1f} MB peak, {end:.1f} MB at end")
    for line in said:
        print(f"hub said: {line}")
    print(f"ECU: {ecu_r['ticks']} of {ticks} ticks diagnosed")
    write_figures(args.json, "hub", figures)


if __name__ == "__main__":
    main()
