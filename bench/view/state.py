"""What the view knows of the bus: the latest frame of each DBC message, decoded through
the DBC at the display's pace, kept in ring buffers; DM1 and DM2 through their J1939-21
reassembly; the bus's health.

Frames come in at any rate (an accelerated run sends 20 times more than a real one): each
is only kept as its message's latest raw frame, and ``flush`` (every FLUSH_S of the
frames' own time) decodes those that changed into one point each, so the work and the
memory per second are bounded by the display, not by the bus. The series are one ring
buffer of SERIES_POINTS rows: memory stays flat over any run. J1939 transport frames
are never decimated: a BAM is reassembled from all of them.

It knows the diagnosis through the frames and the calibration's names: a system's fault
bits and test numbers (``[systemN]``), each DTC's SPN and description (``[dtc.*]``),
the wheel radius for the vehicle speed.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass, field

import can

from bench.view.dm1 import PGNS, Dm1Receiver
from ecu_diag.calibration import load_calibration
from truckbus import diag
from truckbus.busload import frame_bits
from truckbus.dbc import load_database

FLUSH_S = 0.025             # frames' time between two decodes of the latest frames [s]
SERIES_POINTS = 4000        # rows of the series kept (100 s of frames at FLUSH_S)
LOAD_WINDOW_S = 1.0         # the bus load's window [s]
PLANT_SILENT_S = 3.5 * 0.0125   # the ECU's watchdog timeout: 3.5 ticks [s]
TICK_S = 0.0125             # the plant's tick (the DBC's 12.5 ms cycle) [s]
PLANT_SIGNALS = {           # what the page shows of the plant: DBC signal -> (label, unit)
    "w_w": ("vehicle speed", "km/h"), "gear": ("gear", ""), "SoC_est": ("SoC estimate", ""),
    "U_batt_a": ("battery voltage", "V"), "I_batt": ("battery current", "A"),
    "T_em": ("EM torque", "N m"), "T_ice_req": ("engine torque request", "N m")}
# what the page plots, by DBC signal: the plant's (the wheel speed shown as the vehicle's,
# in km/h) and each test's T/J, valid and alarm
SERIES = (*PLANT_SIGNALS, *(f"test{k}_{what}" for k in range(1, 9)
                            for what in ("T_over_J", "valid", "alarm")))
HEALTH = ("bad_crc", "bad_counter", "bad_dlc", "unknown_id", "out_of_range", "timeouts")


class Rows:
    """A ring buffer of rows, one per decode: {"t": time [s], "ts": the newest frame's
    timestamp [s], series name: value}; and how many were ever added, so a reader takes
    what is new since it last looked."""

    def __init__(self, points: int = SERIES_POINTS):
        self.rows: deque = deque(maxlen=points)
        self.added = 0

    def add(self, row: dict) -> None:
        self.rows.append(row)
        self.added += 1

    def since(self, seen: int) -> list[dict]:
        new = min(self.added - seen, len(self.rows))
        return [self.rows[i] for i in range(len(self.rows) - new, len(self.rows))] if new > 0 else []


@dataclass
class Dtc:
    code: str               # ISO 15031-6 form, P1A02-00
    spn: int
    fmi: int
    occurrences: int
    description: str


@dataclass
class Snapshot:
    """The state as the page shows it at one moment."""
    system: int | None
    tick: int | None
    candidates: list[str] | None
    tests: dict[int, dict] = field(default_factory=dict)     # n -> T_over_J, valid, alarm
    plant: dict[str, float] = field(default_factory=dict)
    dtcs: list[Dtc] = field(default_factory=list)
    lamps: dict[str, int] = field(default_factory=dict)
    health: dict[str, int] = field(default_factory=dict)
    plant_silent_s: float | None = None
    bus_load: float = 0.0
    frames: int = 0
    bus: str = ""


class ViewState:
    def __init__(self, db=None, calibration: dict | None = None, bitrate: int = 500_000):
        self.db = db or load_database()
        cal = calibration or load_calibration()
        self.r_w = cal["model"]["driveline"]["r_w"]
        self._scale = {name: 3.6 * self.r_w if name == "w_w" else 1.0 for name in SERIES}
        self.faults = {n: cal[f"system{n}"]["faults"] for n in (1, 2, 3)}
        self.test_names = {n: list(cal[f"system{n}"]["tests"]) for n in (1, 2, 3)}
        self.by_spn = {(d["spn"], d["fmi"]): d for d in cal["dtc"].values()}
        self.bitrate = bitrate
        self.lock = threading.Lock()
        self._messages = {m.frame_id: m for m in self.db.messages}
        self.reset()

    def reset(self) -> None:
        """Forget everything seen (a log played from its start again)."""
        with self.lock:
            self._latest: dict[int, can.Message] = {}
            self._changed: set[int] = set()
            self._dm1 = Dm1Receiver()
            self._dm1_seen = 0
            self.values: dict[str, dict] = {}       # message name -> decoded signals
            self.series = Rows()
            self.tick: int | None = None
            self.dtcs: list[Dtc] = []
            self.lamps: dict[str, int] = {}
            self.frames = 0
            self._bits: deque = deque()             # (timestamp, bits) of the load window
            self._last_plant: float | None = None
            self._last_flush: float | None = None
            self.now: float | None = None           # the latest frame's timestamp
            self.status = "waiting for frames"

    # -- frames in -----------------------------------------------------------------
    def on_frame(self, msg: can.Message) -> None:
        with self.lock:
            self.frames += 1
            self.now = msg.timestamp
            self._bits.append((msg.timestamp, frame_bits(len(msg.data), msg.is_extended_id)))
            while self._bits and self._bits[0][0] < msg.timestamp - LOAD_WINDOW_S:
                self._bits.popleft()
            ident = msg.arbitration_id
            if msg.is_extended_id and (ident >> 8 & 0x3FFFF) in _TRANSPORT_OR_DM:
                self._dm1.feed([msg])
                self._take_dm1()
            elif ident in self._messages:
                self._latest[ident] = msg
                self._changed.add(ident)
                if self._messages[ident].senders == ["PLANT"]:
                    self._last_plant = msg.timestamp
            if self._last_flush is None or msg.timestamp - self._last_flush >= FLUSH_S:
                self._flush(msg.timestamp)

    def flush(self) -> None:
        """Decode what changed since the last flush (the end of a log, a page's update)."""
        with self.lock:
            if self.now is not None:
                self._flush(self.now)

    def _flush(self, now: float) -> None:
        self._last_flush = now
        for ident in sorted(self._changed):
            msg, m = self._latest[ident], self._messages[ident]
            try:
                values = m.decode(msg.data, decode_choices=False)
            except Exception:                   # a frame the DBC cannot decode: left out
                continue
            self.values[m.name] = values
            if "tick" in values:
                self.tick = int(values["tick"])
        self._changed.clear()
        row = {name: value * self._scale[name] for name in SERIES
               if (value := self._value(name)) is not None}
        if row:
            self.series.add({"t": (self.tick or 0) * TICK_S, "ts": now, **row})

    def _value(self, signal: str) -> float | None:
        for values in self.values.values():
            if signal in values:
                return float(values[signal])
        return None

    def _take_dm1(self) -> None:
        for pgn, sa, lamps, dtcs in self._dm1.decoded[self._dm1_seen:]:
            if pgn == PGNS[0] and sa == diag.ECU_ADDRESS:
                self.lamps = {k: int(v) for k, v in lamps.items()}
                self.dtcs = [self._dtc(spn, fmi, oc) for spn, fmi, oc in dtcs if spn or fmi]
        self._dm1_seen = len(self._dm1.decoded)

    def _dtc(self, spn: int, fmi: int, oc: int) -> Dtc:
        d = self.by_spn.get((spn, fmi))
        if d is None:
            return Dtc(f"SPN {spn} FMI {fmi}", spn, fmi, oc, "(not in the calibration)")
        return Dtc(diag.dtc_code(d["uds"]), spn, fmi, oc, d["description"])

    # -- what the page reads ------------------------------------------------------
    def snapshot(self, wall: float | None = None) -> Snapshot:
        """The state now; ``wall``: the wall clock, for the plant's silence (live)."""
        with self.lock:
            cand = self.values.get("ECU_CANDIDATES")
            system = int(cand["system"]) if cand and cand["system"] in (1, 2, 3) else None
            names = None
            if cand and system:
                names = [f for i, f in enumerate(self.faults[system]) if int(cand["candidates"]) >> i & 1]
            tests = {}
            for k in range(1, 9):
                v = self._value(f"test{k}_T_over_J")
                if v is not None and (system is None or k <= len(self.test_names[system])):
                    tests[k] = {"T_over_J": v, "valid": bool(self._value(f"test{k}_valid")),
                                "alarm": bool(self._value(f"test{k}_alarm"))}
            health = {k: int(self.values[m][k]) for m in ("ECU_HEALTH_1", "ECU_HEALTH_2")
                      if m in self.values for k in HEALTH if k in self.values[m]}
            plant = {s: v * self._scale[s] for s in PLANT_SIGNALS
                     if (v := self._value(s)) is not None}
            silent = None
            if wall is not None and self._last_plant is not None:
                silent = max(0.0, wall - self._last_plant)
            load = sum(b for _, b in self._bits) / LOAD_WINDOW_S / self.bitrate
            return Snapshot(system, self.tick, names, tests, plant, list(self.dtcs),
                            dict(self.lamps), health, silent, load, self.frames, self.status)


# J1939 PGNs whose frames go to the DM1 receiver: TP.CM, TP.DT, DM1, DM2
_TRANSPORT_OR_DM = {0xECFF, 0xEBFF, *(int(p) for p in PGNS)}
