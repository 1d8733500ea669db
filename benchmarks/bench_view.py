"""Benchmark: truck-bench view followed in Debian's chromium (Playwright), as a user runs it.

1. Real time: hub, ECU and plant (--realtime, 60 s of FTP75) with the view and one page,
   then ``--browsers`` pages at once. Each page measures frame to screen after each
   paint, for the newest frame the update brought (window.viewLatency) and for the
   oldest (window.viewLatencyOldest: the one just after the previous update's newest,
   which waited longest). Target: p99 <= 250 ms for the oldest, with one page.
2. Accelerated, about an hour (FTP75 twice, scenarios/ftp75x2.toml) with the view and one
   page: the run's real-time factor against the same loop without the view in this run,
   what the hub says of the view (a stalled reader loses frames, a slow one holds the
   senders back), the page's frame to screen as in 1, the frames the page
   counted against those sent, how long the page took to show the last frame, and the
   view server's RSS and the page's JS heap sampled every 2 s. Targets: no stall, every
   frame, memory flat.
3. The same run, recorded by the hub, played by the view in one page as a run at
   ``--pace`` (20) times real time: the playback's wall time against its due time, and
   the frames the page counted. Target: on time, every frame.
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


def latency(xs: list[float]) -> dict:
    return {"samples": len(xs), "p50": round(statistics.median(xs), 1),
            "p99": round(percentile(xs, 0.99), 1), "max": round(max(xs), 1)}


RESET_JS = "() => { window.viewLatency = []; window.viewLatencyOldest = []; }"
LATENCY_JS = "() => [window.viewLatency || [], window.viewLatencyOldest || []]"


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
            tab.evaluate(RESET_JS)
        plant = loop.run_plant(["--cycle", "ftp75", "--duration", str(seconds), "--realtime",
                                "--quiet"], out / "plant.json")
        plant.wait()
        ecu.wait()
        lat = [tab.evaluate(LATENCY_JS) for tab in tabs]
        for tab in tabs:
            tab.close()
    return {"seconds": seconds, "pages": pages,
            "latency_ms": [latency(newest) for newest, _ in lat],
            "oldest_ms": [latency(oldest) for _, oldest in lat]}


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
        if tab is not None:
            tab.evaluate(RESET_JS)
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
            newest, oldest = tab.evaluate(LATENCY_JS)
            result["latency_ms"], result["oldest_ms"] = latency(newest), latency(oldest)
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
                   "stalled": int(re.search(r"(\d+) stalled clients", said).group(1)),
                   "held_back": int(re.search(r"held the senders back (\d+) times", said).group(1)),
                   "held_back_s": float(re.search(r"back \d+ times, ([0-9.]+) s", said).group(1))})
    if with_view:
        result["view_rss_mb"] = {"start": round(rss[0], 1), "peak": round(max(rss), 1),
                                 "end": round(rss[-1], 1)}
        result["page_heap_mb"] = {"start": round(heap[0], 1), "peak": round(max(heap), 1),
                                  "end": round(heap[-1], 1)}
    return result


def playback(browser, scenario: Path, pace: float) -> dict:
    """The same run recorded by the hub, then played by the view at the speed that makes it
    ``pace`` times real time in simulated seconds (the log's stamps are the accelerated
    run's wall clock): followed if the playback takes its due time and the page counts
    every frame."""
    out = Path(tempfile.mkdtemp(prefix="bench-view-log-"))
    with ClosedLoop(out, system=1) as loop:
        loop.start_hub()
        ecu = loop.start_ecu(out / "ecu.json", idle_s=2.0)
        time.sleep(0.5)
        loop.run_plant([str(scenario), "--quiet"], out / "plant.json").wait()
        ecu.wait()
        loop.stop_all()
        lines = loop.hub_log.read_text().splitlines()
        first, last = (float(line.split()[0].strip("()")) for line in (lines[0], lines[-1]))
        sim_s = json.loads((out / "plant.json").read_text())["sim_time_s"]
        speed = pace * (last - first) / sim_s
        p = loop._start(["bench.cli", "view", "--port", "0", "--log", str(loop.hub_log),
                         "--speed", f"{speed:g}"], stdout=subprocess.PIPE,
                        stderr=subprocess.DEVNULL, text=True)
        page_url = re.search(r"http://127\.0\.0\.1:\d+/", p.stdout.readline()).group(0)
        tab = browser.new_page()
        tab.goto(page_url)
        tab.wait_for_selector("text=paused", timeout=120000)
        t0 = time.perf_counter()
        tab.click("text=play")
        tab.wait_for_selector("text=at its end", timeout=int(3e6))
        wall = time.perf_counter() - t0
        time.sleep(1.0)
        shown = tab.evaluate(FRAMES_JS)
        tab.close()
    return {"pace": pace, "speed": round(speed, 3), "sim_time_s": sim_s,
            "log_s": round(last - first, 1), "log_frames": len(lines),
            "wall_s": round(wall, 1), "due_s": round((last - first) / speed, 1),
            "page_frames": shown}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="real-time run [s] (60)")
    ap.add_argument("--browsers", type=int, default=3, help="pages at once in real time (3)")
    ap.add_argument("--scenario", type=Path, default=SCENARIOS / "ftp75x2.toml",
                    help="the accelerated run (default: FTP75 twice, about an hour)")
    ap.add_argument("--pace", type=float, default=20.0,
                    help="the log played as a run this many times real time (20)")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the figures there too")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"),
                                     args=["--no-sandbox", "--enable-precise-memory-info"])
        rts = [real_time(browser, args.seconds, n) for n in sorted({1, args.browsers})]
        base = accelerated(browser, args.scenario, with_view=False)
        acc = accelerated(browser, args.scenario, with_view=True)
        log = playback(browser, args.scenario, args.pace)
        browser.close()
    for r in rts:
        print(f"real time, {r['seconds']:.0f} s of FTP75, {r['pages']} browser(s) at once: frame to "
              "screen p99 " + ", ".join(f"{x['p99']:.0f} ms" for x in r["oldest_ms"])
              + " (oldest frame of an update), " + ", ".join(f"{x['p99']:.0f} ms" for x in
                                                             r["latency_ms"]) + " (newest)")
    print(f"accelerated, {acc['sim_time_s']:.0f} s: {acc['realtime_factor']:.1f}x real time with "
          f"the view, {base['realtime_factor']:.1f}x without it (ratio "
          f"{acc['realtime_factor'] / base['realtime_factor']:.2f}); the hub stalled "
          f"{acc['stalled']} readers and was held back {acc['held_back']} times; frame to "
          f"screen p99 {acc['oldest_ms']['p99']:.0f} ms; the page counted {acc['page_frames']} "
          f"frames of {acc['plant_frames'] + acc['ecu_frames']} sent, the last shown "
          f"{acc['catch_up_s']:.1f} s after the ECU stopped")
    print(f"view server RSS {acc['view_rss_mb']['start']:.0f} -> peak {acc['view_rss_mb']['peak']:.0f} "
          f"-> end {acc['view_rss_mb']['end']:.0f} MB; page JS heap {acc['page_heap_mb']['start']:.1f} "
          f"-> peak {acc['page_heap_mb']['peak']:.1f} -> end {acc['page_heap_mb']['end']:.1f} MB")
    print(f"that run's log played as a {log['pace']:g}x run (--speed {log['speed']:g}): "
          f"{log['wall_s']:.1f} s (due "
          f"{log['due_s']:.1f} s); the page counted {log['page_frames']} of {log['log_frames']} "
          "frames")
    write_figures(args.json, "view", {"real_time": rts, "accelerated": acc, "baseline": base,
                                      "playback": log,
                                      "target": "p99 <= 250 ms; no stall; memory flat"})


if __name__ == "__main__":
    sys.exit(main())
