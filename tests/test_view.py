"""truck-bench view in a real browser: Debian's chromium, headless, driven by Playwright.
The hub, the ECU, the plant and the view run as processes of their own, stopped by the
tests. BROWSER_REQUIRED=1 (.ci/run) makes a missing browser a failure, not a skip."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time

import can
import pytest

from bench.closed_loop import ClosedLoop
from truckbus.bus import close_lost
from truckbus.dbc import load_database
from truckbus.packer import Packer

pytestmark = pytest.mark.slow      # drives whole cycles (make check leaves it out)

CHROMIUM = shutil.which("chromium")
if CHROMIUM is None:
    if os.environ.get("BROWSER_REQUIRED") == "1":
        raise RuntimeError("chromium is not installed (apt-get install chromium)")
    pytest.skip("chromium is not installed (apt-get install chromium)", allow_module_level=True)
playwright = pytest.importorskip("playwright.sync_api")

DB = load_database()
DM1 = DB.get_message_by_name("DM1")
LAMPS = {"protect_lamp": 0, "amber_warning_lamp": 1, "red_stop_lamp": 0, "malfunction_lamp": 0,
         "flash_lamps": 0xFF}


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _started(p: subprocess.Popen, pattern: str) -> str:
    line = p.stdout.readline()
    m = re.search(pattern, line)
    if not m:
        p.kill()
        raise RuntimeError(f"{p.args} did not start: {line!r} {p.stderr.read() if p.stderr else ''}")
    return m.group(0)


def _view(loop: ClosedLoop, *args: str) -> str:
    p = loop._start(["bench.cli", "view", "--port", "0", *args], stdout=subprocess.PIPE,
                    stderr=subprocess.DEVNULL, text=True)
    return _started(p, r"http://127\.0\.0\.1:\d+/")


def _hub(loop: ClosedLoop, port: int) -> subprocess.Popen:
    p = loop._start(["plant_sim", "hub", "--port", str(port)], stdout=subprocess.PIPE, text=True)
    _started(p, r"ws://[0-9.]+:\d+/")
    return p


def _dm1(spn: int, fmi: int, counter: int = 0) -> can.Message:
    values = {**LAMPS, "spn_low": spn & 0xFFFF, "spn_high": spn >> 16, "fmi": fmi,
              "occurrence_count": 1, "spn_conversion": 0}
    return Packer([DM1]).encode(DM1, values, counter)


# every data-* attribute on the page, through Bokeh's shadow roots, in one evaluation
COLLECT_JS = """() => {
    const out = [];
    const walk = (root) => root.querySelectorAll("*").forEach((e) => {
        if (e.shadowRoot) walk(e.shadowRoot);
        for (const a of e.getAttributeNames())
            if (a.startsWith("data-")) out.push([a, e.getAttribute(a), e.getAttribute("data-test")]);
    });
    walk(document);
    return out;
}"""


def _attributes(page) -> list[tuple[str, str, str | None]]:
    return page.evaluate(COLLECT_JS)


def _frames(page) -> int:
    return next(int(v) for a, v, _ in _attributes(page) if a == "data-frames")


def _caught_up(page, timeout_s: float = 60.0) -> None:
    """Wait until the page has shown every frame: its count still for a second."""
    deadline, last = time.monotonic() + timeout_s, -1
    while (n := _frames(page)) != last:
        assert time.monotonic() < deadline, "the view did not catch up"
        last = n
        time.sleep(1.0)


def _state(page) -> dict:
    """What the page shows: each test's T/J, the candidates, the DTCs."""
    seen = _attributes(page)
    return {"tj": {test: float(v) for a, v, test in seen if a == "data-tj"},
            "candidates": next((v for a, v, _ in seen if a == "data-candidates"), None),
            "dtcs": sorted(v for a, v, _ in seen if a == "data-dtc")}


def test_a_dtc_set_on_the_bus_appears_on_the_page_within_1_s(browser, tmp_path):
    with ClosedLoop(tmp_path, hub_log=False) as loop:
        url = loop.start_hub()
        page = browser.new_page()
        page.goto(_view(loop, "-i", "remote", "-c", url))
        page.wait_for_selector("text=listening on remote", timeout=20000)
        with can.Bus(interface="remote", channel=url) as bus:
            t0 = time.monotonic()
            bus.send(_dm1(520194, 7))                          # P1A03-00, f_pe
            page.wait_for_selector("[data-dtc='P1A03-00']", timeout=5000)
            shown_s = time.monotonic() - t0
        page.close()
    assert shown_s < 1.0, shown_s


def test_the_page_recovers_when_the_hub_restarts(browser, tmp_path):
    port = _free_port()
    with ClosedLoop(tmp_path, hub_log=False) as loop:
        hub = _hub(loop, port)
        url = f"ws://127.0.0.1:{port}/"
        page = browser.new_page()
        page.goto(_view(loop, "-i", "remote", "-c", url))
        page.wait_for_selector("text=listening on remote", timeout=20000)
        bus = can.Bus(interface="remote", channel=url)
        try:
            bus.send(_dm1(520194, 7))
            page.wait_for_selector("[data-dtc='P1A03-00']", timeout=5000)
            hub.kill()
            hub.wait()
            page.wait_for_selector("text=reconnecting", timeout=10000)
        finally:
            close_lost(bus)                                   # its hub is gone
        _hub(loop, port)
        page.wait_for_selector("text=listening on remote", timeout=20000)
        with can.Bus(interface="remote", channel=url) as bus:
            bus.send(_dm1(639, 9))                             # U0100-00
            page.wait_for_selector("[data-dtc='U0100-00']", timeout=5000)
        page.close()


@pytest.fixture(scope="module")
def live(browser, tmp_path_factory):
    """A fault run over the hub, accelerated, watched live: the page's final state and the
    hub's log."""
    out = tmp_path_factory.mktemp("view")
    scenario = out / "pe.toml"
    scenario.write_text('cycle = "ftp75"\nduration_s = 40\nseed = 5\n[[faults]]\n'
                        'name = "f_pe"\nstart_s = 20.0\nmagnitude = 0.5\n')
    with ClosedLoop(out, system=1) as loop:
        url = loop.start_hub()
        page = browser.new_page(viewport={"width": 1400, "height": 1300})
        page.goto(_view(loop, "-i", "remote", "-c", url))
        page.wait_for_selector("text=listening on remote", timeout=20000)
        ecu = loop.start_ecu(out / "ecu.json", idle_s=1.5)
        time.sleep(0.5)
        plant = loop.run_plant([str(scenario), "--quiet"], out / "plant.json")
        assert plant.wait(120) == 0 and ecu.wait(60) == 0
        _caught_up(page)
        state = _state(page)
        page.screenshot(path=os.environ.get("VIEW_SCREENSHOT", str(out / "view.png")))
        page.close()
    return out, state


def _last_decoded(log) -> dict:
    """The last ECU_TEST_STATUS values of the log, by test number."""
    ids = {m.frame_id: m for m in DB.messages if m.name.startswith("ECU_TEST_STATUS")}
    last = {}
    for line in log.read_text().splitlines():
        ident, data = line.split()[2].split("#")
        if int(ident, 16) in ids:
            last.update(ids[int(ident, 16)].decode(bytes.fromhex(data)))
    return last


def test_the_t_over_j_shown_equal_the_decoded_frames(live):
    out, state = live
    last = _last_decoded(out / "hub.log")
    report = json.loads((out / "ecu.json").read_text())
    assert state["tj"] and state["dtcs"] == ["P1A03-00"] and state["candidates"] == "f_pe"
    for k, name in enumerate(["T1", "T2", "T3", "T4"], start=1):
        assert state["tj"][name] == pytest.approx(last[f"test{k}_T_over_J"], abs=5e-4), name
    assert [d["dtc"] for d in report["dtcs"]] == ["P1A03-00"]


def test_log_playback_reaches_the_live_runs_final_state(live, browser, tmp_path):
    out, state = live
    with ClosedLoop(tmp_path, hub_log=False) as loop:
        page = browser.new_page()
        page.goto(_view(loop, "--log", str(out / "hub.log"), "--speed", "50"))
        page.wait_for_selector("text=paused", timeout=20000)
        page.click("text=play")
        page.wait_for_selector("text=at its end", timeout=60000)
        time.sleep(0.5)
        played = _state(page)
        page.close()
    assert played == state


def test_view_refuses_bad_arguments_in_one_line(tmp_path):
    for args, where in ((["--log", str(tmp_path / "none.log")], "none.log"),
                        (["--log", "x.log", "-i", "virtual"], "--log"),
                        (["--speed", "0", "--log", "x.log"], "--speed")):
        p = subprocess.run([sys.executable, "-m", "bench.cli", "view", "--port", "0", *args],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and where in p.stderr and "Traceback" not in p.stderr, p.stderr
