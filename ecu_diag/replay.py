"""Diagnose a candump -L log offline: plant frames in, ECU frames regenerated and
compared with the ECU frames in the log."""

from __future__ import annotations

import datetime
import time
from pathlib import Path

import can

from ecu_diag.ecu import Ecu
from truckbus.dbc import ECU, messages_from


class LogError(ValueError):
    """The log file is missing or malformed; the message names the file and line."""


def read_log(path: Path):
    if not path.is_file():
        raise LogError(f"{path}: no such log file")
    with path.open() as f:
        for lineno, line in enumerate(f, start=1):
            if not line.strip():
                continue
            try:
                yield _parse(line)
            except ValueError as exc:
                raise LogError(f"{path}:{lineno}: not a candump -L line ({exc}): {line.strip()!r}") from None


def _parse(line: str) -> can.Message:
    # "(1700000000.000000) can0 0CFF1003#0011223344556677" with an optional " R"/" T"
    parts = line.split()
    if len(parts) < 3 or not (parts[0].startswith("(") and parts[0].endswith(")")):
        raise ValueError("expected (timestamp) channel id#data")
    ts = float(parts[0][1:-1])
    ident, sep, data = parts[2].partition("#")
    if not sep:
        raise ValueError("missing '#'")
    if data.startswith("R"):
        return can.Message(timestamp=ts, arbitration_id=int(ident, 16),
                           is_extended_id=len(ident) > 3, is_remote_frame=True)
    if len(data) % 2:
        raise ValueError("odd number of hex digits")
    return can.Message(timestamp=ts, arbitration_id=int(ident, 16),
                       is_extended_id=len(ident) > 3, data=bytes.fromhex(data))


def replay(ecu: Ecu, db, path: Path) -> dict:
    ecu_ids = {m.frame_id for m in messages_from(db, ECU)}
    logged, regenerated = [], []
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    for msg in read_log(path):
        if msg.is_extended_id and msg.arbitration_id in ecu_ids:
            logged.append((msg.arbitration_id, bytes(msg.data)))
            continue
        regenerated += [(f.arbitration_id, bytes(f.data)) for f in ecu.on_frame(msg)]
    regenerated += [(f.arbitration_id, bytes(f.data)) for f in ecu.finish()]
    dm1 = db.get_message_by_name("DM1").frame_id
    first_diff = next((i for i, (a, b) in enumerate(zip(logged, regenerated)) if a != b), None)
    if first_diff is None and len(logged) < len(regenerated):
        first_diff = len(logged)
    # DM1 frames after the last regenerated one are the live watchdog's (wall-clock
    # silence at the end of a real-time run), which a replay cannot see
    extra = logged[len(regenerated):]
    if first_diff is None and any(i != dm1 for i, _ in extra):
        first_diff = len(regenerated)
    comparison = {"logged_ecu_frames": len(logged), "regenerated_ecu_frames": len(regenerated),
                  "live_only_dm1_frames": len(extra) if first_diff is None else 0,
                  # a plant-only log (plant-sim run --log) has nothing to compare with
                  "equal": (first_diff is None) if logged else None,
                  "first_difference_index": first_diff}
    return {**ecu.report(), "replay": comparison, "source": str(path), "started_at": started,
            "wall_time_s": round(time.perf_counter() - t0, 3)}
