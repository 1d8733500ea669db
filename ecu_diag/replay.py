"""Diagnose a CAN log offline: plant frames in, ECU frames regenerated and compared with
the ECU frames in the log. A ``.log`` is candump -L, read here line by line so that a bad
line is named; any other format python-can's LogReader reads (OTHER_FORMATS: Vector
.asc and .blf, PCAN .trc, python-can's .csv and .db, ASAM .mf4 with asammdf installed)
goes through it.

The live ECU also sends frames no replay can regenerate: on its own clock while the
plant is silent in a real-time run, and its watchdog's DM1 (Ecu.own_tick,
Ecu.on_silence). They are told by the log's timing, as the live ECU told them: sent
while the ticks came at real-time pace (the watchdog armed) and after the watchdog's
timeout of silence since the last plant frame. They are left out of the comparison and
counted, and the alive counters they used are skipped. The silence itself is the
watchdog's U0100 (Ecu.lose_comm), which the replay's event memory takes as the live one
did, at the first frame of the log after the timeout. A tester's UDS frames are not
replayed (the server's sessions run on wall-clock time); J1939 requests are.
"""

from __future__ import annotations

import datetime
import string
import time
from pathlib import Path

import can

from ecu_diag.ecu import Ecu
from ecu_diag.live import Watchdog
from truckbus import diag
from truckbus.dbc import ECU, messages_from

UDS_IDS = {diag.PHYSICAL_REQUEST_ID, diag.FUNCTIONAL_REQUEST_ID, diag.RESPONSE_ID}


class LogError(ValueError):
    """The log file is missing or malformed; the message names the file and line."""


# the formats python-can's LogReader reads besides candump's .log
OTHER_FORMATS = (".asc", ".blf", ".csv", ".db", ".mf4", ".trc")


def read_log(path: Path):
    if not path.is_file():
        raise LogError(f"{path}: no such log file")
    if path.suffix.lower() in OTHER_FORMATS:
        yield from _read_other(path)
        return
    with path.open("rb") as f:
        for lineno, raw in enumerate(f, start=1):
            try:
                line = raw.decode("ascii")
            except UnicodeDecodeError:
                raise LogError(f"{path}:{lineno}: not a candump -L text log (a byte that is "
                               f"not ASCII)") from None
            if not line.strip():
                continue
            try:
                yield _parse(line)
            except ValueError as exc:
                raise LogError(f"{path}:{lineno}: not a candump -L line ({exc}): "
                               f"{line.strip()[:80]!r}") from None


def _read_other(path: Path):
    """A log of OTHER_FORMATS through python-can's LogReader; one LogError for what it
    cannot read, naming the message it stopped at."""
    kind = path.suffix.lower()
    try:
        reader = can.LogReader(path)
    except ImportError as exc:          # .mf4 needs asammdf
        raise LogError(f"{path}: reading {kind} needs a package that is not installed "
                       f"({exc})") from None
    except Exception as exc:            # python-can's readers raise many types
        raise LogError(f"{path}: not a {kind} log ({type(exc).__name__}: {exc})") from None
    n = 0
    try:
        for msg in reader:
            n += 1
            yield msg
    except Exception as exc:            # as above: a bad record, a truncated file
        raise LogError(f"{path}: message {n + 1}: not a {kind} log record "
                       f"({type(exc).__name__}: {exc})") from None
    finally:
        reader.stop()


def _parse(line: str) -> can.Message:
    # "(1700000000.000000) can0 0CFF1003#0011223344556677" with an optional " R"/" T"
    parts = line.split()
    if len(parts) < 3 or not (parts[0].startswith("(") and parts[0].endswith(")")):
        raise ValueError("expected (timestamp) channel id#data")
    ts = float(parts[0][1:-1])
    ident, sep, data = parts[2].partition("#")
    if not sep:
        raise ValueError("missing '#'")
    # candump writes 3 hex digits for an 11-bit id, 8 for a 29-bit one, nothing else
    if len(ident) not in (3, 8) or not all(c in string.hexdigits for c in ident):
        raise ValueError(f"CAN id {ident!r}: expected 3 or 8 hex digits")
    if int(ident, 16) > (0x7FF if len(ident) == 3 else 0x1FFFFFFF):
        raise ValueError(f"CAN id {ident}: beyond {'11' if len(ident) == 3 else '29'} bits")
    if data.startswith("R"):
        return can.Message(timestamp=ts, arbitration_id=int(ident, 16),
                           is_extended_id=len(ident) > 3, is_remote_frame=True)
    if len(data) % 2:
        raise ValueError("odd number of hex digits")
    return can.Message(timestamp=ts, arbitration_id=int(ident, 16),
                       is_extended_id=len(ident) > 3, data=bytes.fromhex(data))


def replay(ecu: Ecu, db, path: Path) -> dict:
    ecu_ids = {m.frame_id: m.name for m in messages_from(db, ECU)}
    com = ecu.com_calibration
    dog = Watchdog(ecu.dt, com["timeout_ticks"], com["realtime_ratio"])
    late = dog.timeout_s
    logged, regenerated = [], []
    live_only = uds_frames = 0
    last_plant = None
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    for msg in read_log(path):
        ident = msg.arbitration_id if msg.is_extended_id else None
        silent = dog.armed and last_plant is not None and msg.timestamp - last_plant > late
        if silent:                              # the live ECU's watchdog saw this silence
            ecu.lose_comm(msg.timestamp - last_plant)
        if ident in ecu_ids or ecu.j1939.is_own(msg):
            if silent:
                live_only += 1                  # the ECU's own clock or its watchdog
                if ident in ecu_ids:
                    ecu.skip_counter(ecu_ids[ident])
            else:
                logged.append((msg.arbitration_id, bytes(msg.data)))
            continue
        if ident in UDS_IDS:
            uds_frames += 1
            continue
        if not ecu.j1939.is_request(msg):
            last_plant = msg.timestamp
        regenerated += [(f.arbitration_id, bytes(f.data)) for f in ecu.on_frame(msg)]
        dog.saw(msg.timestamp, ecu.last_tick)
    regenerated += [(f.arbitration_id, bytes(f.data)) for f in ecu.finish()]
    first_diff = next((i for i, (a, b) in enumerate(zip(logged, regenerated)) if a != b), None)
    if first_diff is None and len(logged) != len(regenerated):
        first_diff = min(len(logged), len(regenerated))
    comparison = {"logged_ecu_frames": len(logged), "regenerated_ecu_frames": len(regenerated),
                  "live_only_frames": live_only, "uds_frames_not_replayed": uds_frames,
                  # a plant-only log (plant-sim run --log) has nothing to compare with
                  "equal": (first_diff is None) if logged else None,
                  "first_difference_index": first_diff}
    return {**ecu.report(), "replay": comparison, "source": str(path), "started_at": started,
            "wall_time_s": round(time.perf_counter() - t0, 3)}
