"""Benchmark: truck-bench view followed in Debian's chromium (Playwright), as a user runs it.

1. Real time: hub, ECU and plant (--realtime, 60 s of FTP75) with the view and
   ``--browsers`` pages at once; each page measures frame to screen (window.viewLatency:
   the newest frame's timestamp against the clock after the next paint). Target: p99
   <= 250 ms in every page.
2. Accelerated, about an hour (FTP75 twice, scenarios/ftp75x2.toml) with the view and one
   page: the run's real-time factor against the same loop without the view in this run,
   what the hub says of the view (a stalled reader loses frames), the frames the page
   counted against those sent, how long the page took to show the last frame, and the
   view server's RSS and the page's JS heap sampled every 2 s. Targets: no stall, every
   frame, memory flat.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench.closed_loop import ClosedLoop
from bench.docs import write_figures

SAMPLE_S = 2.0
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
FRAMES_JS = """() => {
    let n = null;
    const walk = (root) => root.querySelectorAll("*").forEach((e) => {
        if (e.shadowRoot) walk(e.shadowRoot);
        if (e.hasAttribute("data-frames")) n = Number(e.getAttribute("data-frames"));
    });
    walk(document);
    return n;
}"""


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for {pid}")


def start_view(loop: ClosedLoop, url: str) -> tuple[subprocess.Popen, str]:
    p = loop._start(["bench.cli", "view", "--port", "0", "-i", "remote", "-c", url],
                    stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    m = re.search(r"http://127\.0\.0\.1:\d+/", p.stdout.readline())
    if not m:
        raise RuntimeError("the view did not start")
    return p, m.group(0)


def percentile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, max(0, round(q * len(xs)) - 1))]


def real_time(browser, seconds: float, pages: int) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench-view-rt-"))
    with ClosedLoop(out, system=1, hub_log=False) as loop:
        url = loop.start_hub()
        _, page_url = start_view(loop, url)
        tabs = [browser.new_page() for _ in range(pages)]
        for tab in tabs:
            tab.goto(page_url)
            tab.wait_for_selector("text=listening on remote", timeout=30000)
        ecu = loop.start_ecu(out / "ecu.json", idle_s=2.0)
        time.sleep(0.5)
        for tab in tabs:                            # from the first frame on
            tab.evaluate("() => { window.viewLatency = []; }")
        plant = loop.run_plant(["--cycle", "ftp75", "--duration", str(seconds), "--realtime",
                                "--quiet"], out / "plant.json")
        plant.wait()
        ecu.wait()
        lat = [tab.evaluate("() => window.viewLatency || []") for tab in tabs]
        for tab in tabs:
            tab.close()
    return {"seconds": seconds, "pages": pages,
            "latency_ms": [{"samples": len(x), "p50": round(statistics.median(x), 1),
                            "p99": round(percentile(x, 0.99), 1), "max": round(max(x), 1)}
                           for x in lat]}


def accelerated(browser, scenario: Path, with_view: bool) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench-view-acc-"))
    rss, heap = [], []
    with ClosedLoop(out, system=1, hub_log=False) as loop:
        url = loop.start_hub(stderr=subprocess.PIPE)
        hub = loop.children[0]
        tab = view = None
        if with_view:
            view, page_url = start_view(loop, url)
            tab = browser.new_page()
            tab.goto(page_url)
            tab.wait_for_selector("text=listening on remote", timeout=30000)
        ecu = loop.start_ecu(out / "ecu.json", idle_s=2.0)
        time.sleep(0.5)
        stop = threading.Event()

        def sample():
            while not stop.is_set():
                rss.append(rss_mb(view.pid))
                stop.wait(SAMPLE_S)
        if with_view:
            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
        t0 = time.perf_counter()
        plant = loop.run_plant([str(scenario), "--quiet"], out / "plant.json")
        while plant.poll() is None:
            if tab is not None:
                heap.append(tab.evaluate("() => performance.memory.usedJSHeapSize") / 2**20)
            time.sleep(SAMPLE_S)
        wall = time.perf_counter() - t0
        ecu.wait()
        result = {}
        if with_view:
            t_end = time.perf_counter()
            last, still = -1, 0
            while still < 2:                        # the page's count still for 2 samples
                n = tab.evaluate(FRAMES_JS)
                still = still + 1 if n == last else 0
                last = n
                time.sleep(0.5)
            result["catch_up_s"] = round(time.perf_counter() - t_end - 1.0, 2)
            result["page_frames"] = last
            stop.set()
            sampler.join()
            tab.close()
        loop.stop_all()
        said = hub.stderr.read()
    summary = json.loads((out / "plant.json").read_text())
    report = json.loads((out / "ecu.json").read_text())
    result.update({"sim_time_s": summary["sim_time_s"], "wall_s": round(wall, 1),
                   "realtime_factor": round(summary["sim_time_s"] / wall, 1),
                   "plant_frames": summary["frames_sent"], "ecu_frames": report["frames_sent"],
                   "stalled": int(re.search(r"(\d+) stalled clients", said).group(1))})
    if with_view:
        result["view_rss_mb"] = {"start": round(rss[0], 1), "peak": round(max(rss), 1),
                                 "end": round(rss[-1], 1)}
        result["page_heap_mb"] = {"start": round(heap[0], 1), "peak": round(max(heap), 1),
                                  "end": round(heap[-1], 1)}
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="real-time run [s] (60)")
    ap.add_argument("--browsers", type=int, default=3, help="pages at once in real time (3)")
    ap.add_argument("--scenario", type=Path, default=SCENARIOS / "ftp75x2.toml",
                    help="the accelerated run (default: FTP75 twice, about an hour)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"),
                                     args=["--no-sandbox", "--enable-precise-memory-info"])
        rt = real_time(browser, args.seconds, args.browsers)
        base = accelerated(browser, args.scenario, with_view=False)
        acc = accelerated(browser, args.scenario, with_view=True)
        browser.close()
    print(f"real time, {rt['seconds']:.0f} s of FTP75, {rt['pages']} browsers at once: frame to "
          "screen " + "; ".join(f"p50 {x['p50']:.0f} ms, p99 {x['p99']:.0f} ms, max {x['max']:.0f} "
                                f"ms ({x['samples']} samples)" for x in rt["latency_ms"]))
    print(f"accelerated, {acc['sim_time_s']:.0f} s: {acc['realtime_factor']:.1f}x real time with "
          f"the view, {base['realtime_factor']:.1f}x without it (ratio "
          f"{acc['realtime_factor'] / base['realtime_factor']:.2f}); the hub stalled {acc['stalled']} "
          f"readers; the page counted {acc['page_frames']} frames of "
          f"{acc['plant_frames'] + acc['ecu_frames']} sent, the last shown {acc['catch_up_s']:.1f} s "
          "after the ECU stopped")
    print(f"view server RSS {acc['view_rss_mb']['start']:.0f} -> peak {acc['view_rss_mb']['peak']:.0f} "
          f"-> end {acc['view_rss_mb']['end']:.0f} MB; page JS heap {acc['page_heap_mb']['start']:.1f} "
          f"-> peak {acc['page_heap_mb']['peak']:.1f} -> end {acc['page_heap_mb']['end']:.1f} MB")
    write_figures(args.json, "view", {"real_time": rt, "accelerated": acc, "baseline": base,
                                      "target": "p99 <= 250 ms; no stall; memory flat"})


if __name__ == "__main__":
    sys.exit(main())
