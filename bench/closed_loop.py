"""Start hub, ECU and plant as three processes and stop them all, whatever happens.

Used by ``make demo`` (``truck-bench loop``, or ``python -m bench.closed_loop``) and the loop benchmark.
Every child is stopped when the run ends, fails, or gets Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


class ClosedLoop:
    def __init__(self, workdir: Path, system: int = 1, hub_log: bool = True):
        self.workdir = workdir
        self.system = system
        self.hub_log = workdir / "hub.log" if hub_log else None
        self.children: list[subprocess.Popen] = []
        self.url = None

    def _start(self, args: list[str], **kw) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-m", *args], **kw)
        self.children.append(p)
        return p

    def start_hub(self, **kw) -> str:
        """``kw``: more Popen arguments (``stderr=subprocess.PIPE``)."""
        args = ["plant_sim", "hub", "--port", "0"]
        if self.hub_log:
            args += ["--log", str(self.hub_log)]
        hub = self._start(args, stdout=subprocess.PIPE, text=True, **kw)
        line = hub.stdout.readline()
        m = re.search(r"ws://[0-9.]+:\d+/", line)
        if not m:
            raise RuntimeError(f"hub did not start: {line!r}")
        self.url = m.group(0)
        return self.url

    def start_ecu(self, report: Path, idle_s: float = 2.0, extra: tuple = ()) -> subprocess.Popen:
        """``extra``: more ecu-diag run arguments (``--nvm FILE``, ``--core c``)."""
        return self._start(["ecu_diag", "run", "--system", str(self.system), "-i", "remote",
                            "-c", self.url, "--stop-after-idle", str(idle_s),
                            "--report", str(report), *extra])

    def run_plant(self, plant_args: list[str], summary: Path) -> subprocess.Popen:
        return self._start(["plant_sim", "run", *plant_args, "-i", "remote", "-c", self.url,
                            "--summary", str(summary)])

    def stop_all(self) -> None:
        for p in reversed(self.children):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        for p in self.children:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop_all()
        return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="truck-bench loop",
        description="Hub, ECU and plant as separate processes on this machine.")
    ap.add_argument("plant_args", nargs=argparse.REMAINDER,
                    help="arguments of plant-sim run (scenario or --cycle, --duration, "
                         "--realtime ...), after --")
    ap.add_argument("--system", type=int, default=1, choices=(1, 2, 3))
    ap.add_argument("--out", type=Path, help="folder for hub.log, ecu.json, plant.json "
                    "(default: a temporary folder)")
    ap.add_argument("--nvm", type=Path, metavar="FILE",
                    help="the ECU keeps its DTC memory in FILE (ecu-diag run --nvm); a tester "
                         "can read it from an ECU started on it later")
    args = ap.parse_args(argv)
    plant_args = [a for a in args.plant_args if a != "--"]
    out = args.out or Path(tempfile.mkdtemp(prefix="closed-loop-"))
    out.mkdir(parents=True, exist_ok=True)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    t0 = time.perf_counter()
    try:
        with ClosedLoop(out, args.system) as loop:
            loop.start_hub()
            ecu = loop.start_ecu(out / "ecu.json",
                                 extra=("--nvm", str(args.nvm)) if args.nvm else ())
            time.sleep(0.5)
            plant = loop.run_plant(plant_args, out / "plant.json")
            if plant.wait() != 0:
                print("closed loop: the plant failed", file=sys.stderr)
                return 1
            if ecu.wait(30) != 0:
                print("closed loop: the ECU failed", file=sys.stderr)
                return 1
    except KeyboardInterrupt:
        print("closed loop: interrupted, all processes stopped", file=sys.stderr)
        return 130
    wall = time.perf_counter() - t0
    plant_s = json.loads((out / "plant.json").read_text())
    ecu_r = json.loads((out / "ecu.json").read_text())
    print(f"closed loop: {plant_s['sim_time_s']:.0f} s simulated in {wall:.1f} s wall "
          f"({plant_s['sim_time_s'] / wall:.1f}x real time including start-up)")
    h = ecu_r["health"]
    print(f"ECU system {ecu_r['system']}: {ecu_r['ticks']} ticks, refused frames "
          + ", ".join(f"{k} {h[k]}" for k in ("unknown_id", "bad_dlc", "bad_crc",
                                              "bad_counter", "out_of_range"))
          + f", timeouts {h['timeouts']}, watchdog events {len(h['watchdog_events'])}")
    for d in ecu_r["dtcs"]:
        events = ", ".join(f"{e['event']} {e['time_s']} s" for e in d["events"])
        print(f"DTC {d['dtc']} SPN {d['spn']} FMI {d['fmi']} ({d['description']}): "
              f"status {d['status']}, {events}")
    if not ecu_r["dtcs"]:
        print("DTCs: none")
    print(f"files: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
