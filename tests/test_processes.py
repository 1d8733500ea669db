"""Two processes over the local hub, as a user runs them: hub log, replay, tools,
a plant that dies, an ECU that restarts. Every process is stopped by the test."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time

import pytest

from bench.closed_loop import ClosedLoop
from truckbus.dbc import DEFAULT_DBC, PLANT, load_database, messages_from

RUN_FIELDS = {"uds", "wall_time_s", "started_at", "source", "health", "bus_lost"}


def _wait(p, timeout):
    try:
        return p.wait(timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{p.args} did not finish in {timeout} s")


@pytest.fixture(scope="module")
def accelerated(tmp_path_factory):
    out = tmp_path_factory.mktemp("loop")
    scenario = out / "pe.toml"          # a power-electronics fault that System 1 isolates
    scenario.write_text('cycle = "ftp75"\nduration_s = 60\nseed = 5\n[[faults]]\n'
                        'name = "f_pe"\nstart_s = 30.0\nmagnitude = 0.5\n')
    with ClosedLoop(out, system=1) as loop:
        loop.start_hub()
        ecu = loop.start_ecu(out / "ecu.json", idle_s=1.5)
        time.sleep(0.5)
        plant = loop.run_plant([str(scenario), "--quiet", "--log", str(out / "plant.log")],
                               out / "plant.json")
        assert _wait(plant, 120) == 0
        assert _wait(ecu, 60) == 0
    return out


@pytest.mark.slow
def test_ecu_diagnoses_every_tick_over_the_hub_and_sets_the_faults_dtc(accelerated):
    r = json.loads((accelerated / "ecu.json").read_text())
    assert r["ticks"] == 60 * 80 + 1 and r["first_tick"] == 0
    assert all(r["health"][k] == 0 for k in ("unknown_id", "bad_dlc", "bad_crc", "bad_counter",
                                             "out_of_range", "timeouts"))
    (dtc,) = r["dtcs"]
    assert dtc["name"] == "f_pe" and 30.0 < dtc["events"][0]["time_s"] < 35.0


@pytest.mark.slow
def test_hub_log_has_every_frame_in_order_and_replay_regenerates_the_ecu_frames(accelerated):
    lines = (accelerated / "hub.log").read_text().splitlines()
    plant_lines = (accelerated / "plant.log").read_text().splitlines()
    plant_in_hub = [ln.split()[2] for ln in lines if ln.split()[2].startswith("0CFF")]
    assert plant_in_hub == [ln.split()[2] for ln in plant_lines]     # same frames, same order
    rep = accelerated / "replay.json"
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(accelerated / "hub.log"),
                        "--system", "1", "--report", str(rep)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    replayed = json.loads(rep.read_text())
    assert replayed["replay"]["equal"] is True and replayed["replay"]["logged_ecu_frames"] > 500
    live = json.loads((accelerated / "ecu.json").read_text())
    # the same DTCs at the same ticks, and everything else but the run's own fields
    assert live["dtcs"] == replayed["dtcs"] and live["dtcs"]
    assert {k: v for k, v in live.items() if k not in RUN_FIELDS} == \
        {k: v for k, v in replayed.items() if k not in RUN_FIELDS | {"replay"}}


@pytest.mark.slow
@pytest.mark.parametrize("core", ["c", "c-float"])
def test_replay_on_the_c_core_sends_the_frames_the_python_ecu_sent(accelerated, core):
    """Frames in, frames out: the C core (double and float32) regenerates every frame the
    live ECU sent on the Python core, and ends with its report."""
    rep = accelerated / f"replay_{core}.json"
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(accelerated / "hub.log"),
                        "--system", "1", "--core", core, "--report", str(rep)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    assert f"({core} core)" in p.stdout
    replayed = json.loads(rep.read_text())
    assert replayed["replay"]["equal"] is True and replayed["replay"]["logged_ecu_frames"] > 500
    live = json.loads((accelerated / "ecu.json").read_text())
    assert (live["core"], replayed["core"]) == ("python", core)
    assert {k: v for k, v in live.items() if k not in RUN_FIELDS | {"core"}} == \
        {k: v for k, v in replayed.items() if k not in RUN_FIELDS | {"replay", "core"}}


@pytest.mark.slow
def test_hub_log_decodes_with_cantools(accelerated):
    head = "\n".join((accelerated / "hub.log").read_text().splitlines()[:12]) + "\n"
    p = subprocess.run([sys.executable, "-m", "cantools", "decode", str(DEFAULT_DBC)],
                       input=head, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "PLANT_SPEED_A(" in p.stdout and "w_ice:" in p.stdout


@pytest.mark.slow
@pytest.mark.parametrize("tool", ["log2asc", "log2long"])
def test_hub_log_converts_with_can_utils(accelerated, tool):
    if shutil.which(tool) is None:
        pytest.skip(f"{tool} not installed (Debian package can-utils)")
    log = accelerated / "hub.log"
    args = [tool, "-I", str(log), "can0"] if tool == "log2asc" else [tool]
    p = subprocess.run(args, stdin=None if tool == "log2asc" else log.open(),
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0
    body = p.stdout.splitlines()
    assert sum("CFF1003" in ln for ln in body) == 60 * 80 + 1


def _plant_sending(loop, within_s: float = 30.0) -> None:
    """Wait until the hub has logged the plant's frames (its start-up time varies with the
    machine's load)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if loop.hub_log.is_file() and "0CFF" in loop.hub_log.read_text():
            return
        time.sleep(0.1)
    pytest.fail(f"no plant frame in the hub log after {within_s:g} s")


@pytest.mark.slow
def test_killed_plant_raises_u0100_within_100_ms_and_the_ecu_keeps_running(tmp_path):
    with ClosedLoop(tmp_path, system=1) as loop:
        loop.start_hub()
        ecu = loop.start_ecu(tmp_path / "ecu.json", idle_s=30)
        time.sleep(0.5)
        plant = loop.run_plant(["--cycle", "ftp75", "--realtime", "--quiet"],
                               tmp_path / "plant.json")
        _plant_sending(loop)
        time.sleep(3.0)
        plant.kill()
        plant.wait()
        t_kill = time.monotonic()
        listing = _tester(loop.url, "dtcs")            # UDS 19 02 while the plant is silent
        time.sleep(max(0.0, 2.6 - (time.monotonic() - t_kill)))
        assert ecu.poll() is None                      # still running
        ecu.terminate()
        assert _wait(ecu, 10) == 0
    # DM1 (below), 19 02 and the memory agree on the watchdog's U0100
    assert "U0100-00" in listing and "testFailed" in listing, listing
    r = json.loads((tmp_path / "ecu.json").read_text())
    (event,) = r["health"]["watchdog_events"]
    (u,) = [d for d in r["dtcs"] if d["name"] == "lost_communication_plant"]
    assert u["events"][0]["tick"] == event["after_tick"] == r["last_tick"]
    lines = [ln.split() for ln in (tmp_path / "hub.log").read_text().splitlines()]
    last_plant = max(float(t[0][1:-1]) for t in lines if t[2].startswith("0CFF"))
    from truckbus.dbc import load_database
    db = load_database()
    dm1 = db.get_message_by_name("DM1")
    u0100 = [float(t[0][1:-1]) for t in lines if t[2].startswith("18FECAF9")
             and db.decode_message(dm1.frame_id, bytes.fromhex(t[2].split("#")[1]))["spn_low"] == 639]
    assert u0100, "no DM1 with the lost-communication DTC"
    assert 0 < u0100[0] - last_plant < 0.100
    # the ECU's own clock: DM1 with U0100 every second, the status frames every 100 ms
    gaps = [b - a for a, b in zip(u0100, u0100[1:])]
    assert len(u0100) >= 3 and all(0.75 < g < 1.25 for g in gaps[1:]), u0100
    status = [float(t[0][1:-1]) for t in lines if t[2].startswith("18FF20F9")]
    after = [t for t in status if t > last_plant]
    assert len(after) >= 20 and max(b - a for a, b in zip(after, after[1:])) < 0.3
    # replay tells the own clock's and the watchdog's frames by the log's timing
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(tmp_path / "hub.log"),
                        "--system", "1", "--report", str(tmp_path / "replay.json")],
                       capture_output=True, text=True, timeout=120)
    report = json.loads((tmp_path / "replay.json").read_text())
    replayed = report["replay"]
    assert p.returncode == 0 and replayed["equal"] is True, replayed
    assert replayed["live_only_frames"] >= len(after) + len(u0100)
    assert report["dtcs"] == r["dtcs"]                  # the replay's memory saw the silence


@pytest.mark.slow
def test_restarted_ecu_resumes_on_the_next_tick(tmp_path):
    with ClosedLoop(tmp_path, system=1) as loop:
        loop.start_hub()
        plant = loop.run_plant(["--cycle", "ftp75", "--realtime", "--quiet", "--duration", "8"],
                               tmp_path / "plant.json")
        _plant_sending(loop)
        time.sleep(1.0)
        first = loop.start_ecu(tmp_path / "ecu1.json", idle_s=30)
        time.sleep(2.0)
        first.kill()
        first.wait()
        second = loop.start_ecu(tmp_path / "ecu2.json", idle_s=1.0)
        assert _wait(plant, 30) == 0
        assert _wait(second, 30) == 0
    r = json.loads((tmp_path / "ecu2.json").read_text())
    assert r["first_tick"] > 80 and r["last_tick"] == 8 * 80     # it started mid-run
    assert r["ticks"] == r["last_tick"] - r["first_tick"] + 1            # no tick lost
    assert all(r["health"][k] == 0 for k in ("bad_dlc", "bad_crc", "bad_counter", "timeouts"))


def _stored(nvm) -> dict:
    from ecu_diag.nvm import Nvm
    payload = Nvm(nvm).load().payload or {}
    stored = payload.get("dtcs", {})
    for e in payload.get("entries", []):         # each DTC's bits with its entry's counters
        stored.setdefault(e["dtc"], {}).update(e)
    return stored


@pytest.mark.slow
def test_an_ecu_killed_by_sigkill_keeps_its_confirmed_dtc_in_the_nvm(tmp_path):
    """kill -9 in the middle of a fault run, once the DTC is confirmed: the ECU restarted
    on the same file begins a new cycle with it (and counts the fault's next occurrence)."""
    from ecu_diag.dem import CONFIRMED, TEST_FAILED
    nvm = tmp_path / "dtc.nvm"
    (tmp_path / "ramp.csv").write_text("time_s,speed_kmh\n0,0\n2,0\n10,50\n60,50\n")
    scenario = tmp_path / "pe.toml"        # System 1 confirms f_pe at 4.2 s of this run
    scenario.write_text(f'cycle = "{tmp_path / "ramp.csv"}"\nduration_s = 12\nseed = 5\n'
                        '[[faults]]\nname = "f_pe"\nstart_s = 3.0\nmagnitude = 0.5\n')
    with ClosedLoop(tmp_path, system=1) as loop:
        loop.start_hub()
        first = loop.start_ecu(tmp_path / "ecu1.json", idle_s=30, extra=("--nvm", str(nvm)))
        time.sleep(0.5)
        plant = loop.run_plant([str(scenario), "--realtime", "--quiet"], tmp_path / "plant.json")
        deadline = time.monotonic() + 12.0
        while not _stored(nvm).get("f_pe", {}).get("status", 0) & CONFIRMED:
            if time.monotonic() > deadline:
                pytest.fail("f_pe was not confirmed in the NVM within 12 s")
            time.sleep(0.1)
        first.kill()                                   # SIGKILL: no report, no clean-up
        first.wait()
        assert not (tmp_path / "ecu1.json").exists()
        second = loop.start_ecu(tmp_path / "ecu2.json", idle_s=1.0, extra=("--nvm", str(nvm)))
        assert _wait(plant, 40) == 0
        assert _wait(second, 30) == 0
    r = json.loads((tmp_path / "ecu2.json").read_text())
    assert r["nvm"]["loaded_from"] == str(nvm) and not r["nvm"]["integrity_failed"]
    (pe,) = [d for d in r["dtcs"] if d["name"] == "f_pe"]
    assert int(pe["status"], 16) & CONFIRMED and pe["occurrences"] == 2   # stored 1, then again
    assert _stored(nvm)["f_pe"]["occurrences"] == 2
    assert not _stored(nvm)["f_pe"]["status"] & TEST_FAILED           # not a stored bit


@pytest.mark.slow
def test_closed_loop_stops_every_process_when_the_plant_fails(tmp_path):
    p = subprocess.run([sys.executable, "-m", "bench.closed_loop", "--out", str(tmp_path),
                        "--", "--cycle", "nonexistent"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 1 and "the plant failed" in p.stderr
    left = subprocess.run(["pgrep", "-f", f"--report {tmp_path}"], capture_output=True, text=True)
    assert left.stdout.strip() == ""


@pytest.mark.slow
def test_plant_realtime_counts_deadline_misses(tmp_path):
    s = tmp_path / "s.json"
    p = subprocess.run([sys.executable, "-m", "plant_sim", "run", "--cycle", "eudc",
                        "--duration", "2", "--realtime", "--log", str(tmp_path / "p.log"),
                        "--summary", str(s), "--quiet"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    summary = json.loads(s.read_text())
    assert summary["wall_time_s"] >= 1.9
    n = len(messages_from(load_database(), PLANT))           # the plant's frames of a tick
    assert "deadline_misses_over_5ms" in summary and summary["frames_sent"] == n * 161


@pytest.mark.slow
def test_plant_log_replays_without_ecu_frames_to_compare(tmp_path):
    log = tmp_path / "p.log"
    subprocess.run([sys.executable, "-m", "plant_sim", "run", "--cycle", "eudc", "--duration",
                    "5", "--log", str(log), "--quiet"], check=True, timeout=60)
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(log), "--system", "1"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "nothing to compare" in p.stdout and "401 ticks" in p.stdout


@pytest.mark.slow
@pytest.mark.parametrize("content, says", [
    ("(0.0) can0 0CFF1003\n", ":1: not a candump -L line"),
    ("(0.0) can0 0CFF1003#ABC\n", "odd number of hex digits"),
    ("garbage\n", ":1:"),
    ("(0.0) can0 -1#00\n", "CAN id '-1': expected 3 or 8 hex digits"),
    ("(0.0) can0 800#00\n", "CAN id 800: beyond 11 bits"),
    ("(0.0) can0 2FFFFFFF#00\n", "CAN id 2FFFFFFF: beyond 29 bits"),
    (b"(0.0) can0 0CFF1003#00\n\xff\xfe\x00binary", ":2: not a candump -L text log"),
])
def test_bad_log_is_refused_with_line_and_reason(tmp_path, content, says):
    log = tmp_path / "bad.log"
    log.write_bytes(content if isinstance(content, bytes) else content.encode())
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(log), "--system", "1"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr and says in p.stderr


def _tester(url: str, *args: str) -> str:
    p = subprocess.run([sys.executable, "-m", "ecu_diag.cli", "tester", "-i", "remote", "-c", url,
                        *args], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return p.stdout


@pytest.mark.slow
def test_the_tester_reads_and_clears_the_memory_of_an_ecu_in_its_own_process(tmp_path):
    """ecu-diag tester (udsoncan over can-isotp, through the hub) against ecu-diag run
    started on an NVM file that holds a confirmed DTC with its freeze frames."""
    from ecu_diag.calibration import load_calibration
    from ecu_diag.dem import Dem
    from ecu_diag.nvm import Nvm
    from truckbus.diag import SNAPSHOT
    cal = load_calibration()
    dem = Dem(cal["dtc"], cal["dem"])
    frame = {f.name: 1.0 for f in SNAPSHOT.fields} | {"vehicle_speed": 42.5, "gear": 7}
    for tick in range(100):
        dem.report("f_pe", True, tick, lambda: frame | {"tick": tick})
    nvm = tmp_path / "dtc.nvm"
    Nvm(nvm).store(dem.stored())
    with ClosedLoop(tmp_path, system=1) as loop:
        url = loop.start_hub()
        loop.start_ecu(tmp_path / "ecu.json", extra=("--nvm", str(nvm)))
        deadline = time.monotonic() + 30
        while True:                    # the ECU answers once it is up
            p = subprocess.run([sys.executable, "-m", "ecu_diag.cli", "tester", "-i", "remote",
                                "-c", url, "--timeout", "1", "read", "FD00"],
                               capture_output=True, text=True, timeout=60)
            if p.returncode == 0 or time.monotonic() > deadline:
                break
        assert "0xFD00 diagnosis system: system 1" in p.stdout, p.stderr
        listing = _tester(url, "dtcs")
        assert "1 DTCs with a status bit" in listing
        assert "P1A03-00  power electronics output voltage not as commanded" in listing
        assert "confirmedDTC" in listing and "warningIndicatorRequested" in listing
        assert "occurrence counter 1, aging counter 0" in listing
        frames = _tester(url, "snapshot", "P1A03")
        assert "freeze frame 0x01 (first failure)" in frames and "freeze frame 0x02 (confirmation)" in frames
        assert "vehicle_speed  42.5 km/h" in frames and "tick           0\n" in frames
        assert "tick           80\n" in frames                  # confirmed after 80 ticks
        assert "all DTCs cleared" in _tester(url, "clear")
        assert "0 DTCs with a status bit" in _tester(url, "dtcs")
    stored = Nvm(nvm).load().payload
    assert stored["entries"] == [] and "f_pe" not in stored["dtcs"]     # cleared on disk too


def test_the_hub_serves_the_can_websocket_and_nothing_else():
    """Before: GET /../../../../etc/passwd on the hub's port returned the file (HTTP 200),
    python-can-remote's web page handler."""
    import http.client
    import threading

    import can

    from plant_sim.hub import Hub
    hub = Hub(0)
    thread = threading.Thread(target=hub.serve_forever, daemon=True)
    thread.start()
    try:
        for path in ("/../../../../etc/passwd", "/index.html", "/", "/%2e%2e/%2e%2e/etc/passwd"):
            conn = http.client.HTTPConnection("127.0.0.1", hub.port, timeout=10)
            conn.request("GET", path)
            r = conn.getresponse()
            body = r.read()
            assert r.status == 404 and b"root:" not in body, (path, r.status)
            conn.close()
        with can.Bus(interface="remote", channel=hub.url) as a, \
                can.Bus(interface="remote", channel=hub.url) as b:
            a.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
            got = b.recv(5.0)
            assert got is not None and got.arbitration_id == 0x123
    finally:
        hub.close()
        thread.join(5.0)


def _stalled_client(port: int):
    """A websocket client of the hub that asks for the bus and then never reads: a raw
    socket with a small receive buffer, so that the kernel holds few frames for it."""
    import base64
    import os
    import socket
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                  "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: can.binary+json.v1\r\n"
                  "\r\n").encode())
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)
    assert head.startswith(b"HTTP/1.1 101"), head
    request = json.dumps({"type": "bus_request", "payload": {"config": {}}}).encode()
    mask = os.urandom(4)                    # a client's frames are masked (RFC 6455)
    sock.sendall(bytes([0x81, 0x80 | len(request)]) + mask +
                 bytes(b ^ mask[i % 4] for i, b in enumerate(request)))
    return sock


@pytest.mark.slow
def test_a_stalled_client_costs_its_queue_and_a_slow_one_loses_nothing(monkeypatch, capsys):
    """Before: every client's queue in the hub was unbounded; a client that never read
    grew the hub from 174 MB to 391 MB over an accelerated FTP75."""
    import threading

    import can

    from plant_sim.hub import Hub, quiet_on_lost_connections
    from truckbus.bus import SEND_ONLY
    monkeypatch.setattr(threading, "excepthook", quiet_on_lost_connections)   # as plant-sim hub
    hub = Hub(0, queue_frames=64, stall_s=0.5)
    server = threading.Thread(target=hub.serve_forever, daemon=True)
    server.start()
    stalled = _stalled_client(hub.port)
    got: list[int] = []
    n = 20000
    try:
        with can.Bus(interface="remote", channel=hub.url, can_filters=SEND_ONLY) as tx, \
                can.Bus(interface="remote", channel=hub.url) as rx:
            def read_slowly():
                while (msg := rx.recv(3.0)) is not None:
                    got.append(int.from_bytes(msg.data, "big"))
                    if len(got) % 50 == 0:
                        time.sleep(0.002)               # slower than the sender
            reader = threading.Thread(target=read_slowly)
            reader.start()
            for i in range(n):
                tx.send(can.Message(arbitration_id=0x100, data=i.to_bytes(4, "big"),
                                    is_extended_id=False))
            reader.join(60.0)
            assert not reader.is_alive()
            (port,) = [c.bus for c in hub.server.clients if c.bus.lossy]
            queued = port.queue.qsize()
            rx.send(can.Message(arbitration_id=0x200, data=b"\x01", is_extended_id=False))
            time.sleep(0.5)
            sent_only = [c.bus for c in hub.server.clients if c.bus.filters]
    finally:
        stalled.close()
        hub.close()
        server.join(5.0)
    assert got == list(range(n))                        # every frame, in order
    assert hub.waits > 1 and hub.waited_s > 0.5         # the slow one held the sender back too
    assert hub.stalled == 1 and queued == 64            # the stalled one holds its queue only
    assert hub.dropped > n - 64 - 10000                 # the rest is dropped for it, counted
    assert sent_only[0].queue.qsize() == 0              # a sender's filter keeps frames off it
    (line,) = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("hub:")]
    assert "127.0.0.1:" in line and "stalled, 64 frames queued" in line


@pytest.mark.slow
def test_the_hubs_death_is_one_line_and_the_report_and_summary_are_written(tmp_path):
    """kill -9 of the hub mid-run. Before: the ECU and the plant exited 2 with [Errno 107]
    and a traceback, and wrote no --report and no --summary."""
    (tmp_path / "flat.csv").write_text("time_s,speed_kmh\n0,0\n5,40\n60,40\n")
    with ClosedLoop(tmp_path, system=1, hub_log=False) as loop:
        hub_url = loop.start_hub()
        hub = loop.children[0]
        ecu = loop._start(["ecu_diag", "run", "--system", "1", "-i", "remote", "-c", hub_url,
                           "--stop-after-idle", "30", "--report", str(tmp_path / "ecu.json")],
                          stderr=subprocess.PIPE, text=True)
        time.sleep(0.5)
        plant = loop._start(["plant_sim", "run", "--cycle", str(tmp_path / "flat.csv"),
                             "--realtime", "--quiet", "-i", "remote", "-c", hub_url,
                             "--summary", str(tmp_path / "plant.json")],
                            stderr=subprocess.PIPE, text=True)
        time.sleep(3.0)
        hub.kill()                                      # SIGKILL
        hub.wait()
        assert _wait(plant, 90) == 2
        assert _wait(ecu, 30) == 2
        for p, name in ((plant, "plant-sim"), (ecu, "ecu-diag")):
            err = p.stderr.read()
            assert "Traceback" not in err, err
            lines = [ln for ln in err.splitlines() if ln.startswith(f"{name}: error:")]
            assert len(lines) == 1 and "lost the bus remote:" + hub_url in lines[0], err
    summary = json.loads((tmp_path / "plant.json").read_text())
    assert summary["bus_lost"] and 0 < summary["frames_sent"]
    report = json.loads((tmp_path / "ecu.json").read_text())
    assert report["bus_lost"] and report["ticks"] > 0


@pytest.mark.slow
def test_the_hubs_log_is_on_the_disk_within_a_second_while_it_runs(tmp_path):
    """Before: buffered until the hub stopped, so a replay of it during a run said
    DIFFERENT."""
    import can
    with ClosedLoop(tmp_path, system=1) as loop:
        url = loop.start_hub()
        with can.Bus(interface="remote", channel=url) as bus:
            for i in range(20):
                bus.send(can.Message(arbitration_id=0x100 + i, data=b"\x01", is_extended_id=False))
            time.sleep(2.5)
            lines = loop.hub_log.read_text().splitlines()
        assert loop.children[0].poll() is None              # the hub still runs
    assert len(lines) == 20 and " can0 100#01" in lines[0]


@pytest.mark.slow
@pytest.mark.parametrize("kind", [".asc", ".blf", ".csv", ".trc"])
def test_replay_reads_every_log_format_python_can_writes(tmp_path, kind):
    """Before: only candump -L; .blf ended in a UnicodeDecodeError with exit 1."""
    import can

    from ecu_diag.replay import read_log
    log = tmp_path / "p.log"
    subprocess.run([sys.executable, "-m", "plant_sim", "run", "--cycle", "eudc", "--duration",
                    "3", "--log", str(log), "--quiet"], check=True, timeout=60)
    other = tmp_path / f"p{kind}"
    with can.Logger(str(other)) as writer:
        for msg in read_log(log):
            writer.on_message_received(msg)
    reports = {}
    for path in (log, other):
        out = tmp_path / f"r{path.suffix}.json"
        p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(path), "--system", "1",
                            "--report", str(out)], capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        reports[path.suffix] = json.loads(out.read_text())
    assert reports[kind]["ticks"] == reports[".log"]["ticks"] == 241
    assert reports[kind]["dtcs"] == reports[".log"]["dtcs"]


def test_a_log_a_reader_cannot_read_is_one_line(tmp_path):
    bad = tmp_path / "bad.blf"
    bad.write_bytes(b"LOGG" + bytes(200))
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(bad), "--system", "1"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().startswith(f"ecu-diag: error: {bad}") and len(p.stderr.strip().splitlines()) == 1
