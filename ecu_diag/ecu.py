"""The diagnostic ECU, transport-agnostic: frames in, frames out, a report.

It runs on the tick carried in the plant's frames, never on its own clock, so the
same frames give the same outputs over any bus or from a log. Only the wall-clock
watchdog (armed when frames come at real-time pace) sees silence; its events are
kept apart in ``health``.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable

import can

from ecu_diag.calibration_schema import COMM_DTC, NVM_DTC
from ecu_diag.com import Com, Tick
from ecu_diag.dem import Dem
from ecu_diag.diagnoser import TestResult
from ecu_diag.nvm import Nvm, NvmError
from ecu_diag.systems import create as create_system
from truckbus.dbc import ECU, DbcError, messages_from
from truckbus.packer import LayoutError, Packer
from truckbus.schedule import due_by_phase, tx_schedule

_NO_TEST = TestResult()         # a status frame's slot beyond the system's tests
_TEST_SIGNAL = re.compile(r"test(\d+)_valid")


def _tests_by_message(messages: list) -> dict[str, list]:
    """The status messages: each one's tests, as (k, its signals test<k + 1>_valid, _alarm
    and _T_over_J), by message name."""
    out = {}
    for m in messages:
        names = {s.name for s in m.signals}
        tests = [int(found.group(1)) - 1 for s in m.signals
                 if (found := _TEST_SIGNAL.fullmatch(s.name))]
        for k in tests:
            signals = (f"test{k + 1}_valid", f"test{k + 1}_alarm", f"test{k + 1}_T_over_J")
            if not set(signals) <= names:
                raise DbcError(f"DBC message {m.name}: {signals[0]} without "
                               f"{' and '.join(signals[1:])}")
            out.setdefault(m.name, []).append((k, signals))
    return out


class Ecu:
    def __init__(self, db, calibration: dict, system: int, diagnoser=None, com: Com | None = None,
                 packed: dict | None = None, nvm: Nvm | None = None):
        """``com``: the ECU's Com: a C core's (core.library.com), or a Com that already
        assembled the ticks, shared by several ECUs that are handed them with ``diagnose``
        (bench.loop); by default the ECU has its own Python Com. ``packed``: messages a C
        core packs itself, by name (core.library.ecu). ``nvm``: where the DTC memory
        outlives the run (ecu_diag.nvm); the run begins a new operation cycle from it."""
        cc = calibration["com"]
        self.system = system
        self.dt = cc["tick_period"]
        self.com = com or Com(db, cc["timeout_ticks"])
        self._dtc_table = calibration["dtc"]
        self.dem = Dem(self._dtc_table)
        self.nvm = nvm
        self.nvm_report = self._load_nvm() if nvm is not None else None
        self.diagnoser = diagnoser or create_system(system, calibration, self.com.signal_bit, self.dt)
        self.tick_listeners: list = []       # called with (tick, outputs) after every tick
        self.state = self.diagnoser.init_state()
        # per fault: the bitmask of the tests that can see it (its tests' results pass it)
        masks = getattr(self.diagnoser, "masks", [])
        self._tests_of = [sum(1 << k for k, m in enumerate(masks) if m >> i & 1)
                          for i in range(len(getattr(self.diagnoser, "faults", [])))]
        tx = messages_from(db, ECU)
        self.tx = {m.name: m for m in tx}
        try:
            self.packer = Packer(tx)
        except LayoutError as exc:
            raise DbcError(f"DBC message {exc}: the ECU cannot pack it") from None
        self.schedule = tx_schedule(db, tx, self.dt)
        self._due = [{slot.message.name for slot in due} for due in due_by_phase(self.schedule)]
        self._order = [(slot.message.name, slot.on_change) for slot in self.schedule]
        self._tests_in = _tests_by_message(tx)
        values = {"ECU_CANDIDATES": self._candidates_values, "ECU_HEALTH_1": self._health_1_values,
                  "ECU_HEALTH_2": self._health_2_values, "DM1": self._dm1_values,
                  **{name: functools.partial(self._status_values, name) for name in self._tests_in}}
        unknown = [m.name for m in tx if m.name not in values]
        if unknown:
            raise DbcError(f"DBC message {unknown[0]}: sent by {ECU}, but the ECU has no "
                           f"content for it")
        # each message's packer, f(counter, tick) -> its bytes: Packer's, or a core's own
        # (``packed``: core.library.ecu's, which pack in C what the C holds)
        self._packers = {name: self._packer(name, f) for name, f in values.items()}
        self._packers.update(packed or {})
        self.tx_counter = dict.fromkeys(self.tx, 0)
        self.frames_sent = 0
        self.outputs = None
        self.first_tick = self.last_tick = None
        self._dm1_index = 0
        self.watchdog_events: list[dict] = []
        self._comm_lost_by_watchdog = False

    # -- input ---------------------------------------------------------------------
    def on_frame(self, frame: can.Message) -> list[can.Message]:
        return self.on_frames([frame])

    def on_frames(self, frames: list[can.Message]) -> list[can.Message]:
        """Frames received in a burst, in order: the frames to send for the ticks they
        complete (the same as frame by frame)."""
        out = []
        for tick in self.com.receive_frames(frames):
            out += self._run_tick(tick)
        return out

    def finish(self) -> list[can.Message]:
        out = []
        for tick in self.com.flush():
            out += self._run_tick(tick)
        return out

    def on_silence(self, silent_s: float) -> list[can.Message]:
        """Wall-clock watchdog: no plant frame for ``silent_s`` (real-time runs only).
        It shows U0100 in DM1 at once, but leaves the event memory, which only frame
        content drives, alone: its events are listed in the report's health."""
        if self._comm_lost_by_watchdog or self.last_tick is None:
            return []
        self._comm_lost_by_watchdog = True
        self.watchdog_events.append({"after_tick": self.last_tick, "silent_s": round(silent_s, 4)})
        frame = self._frame("DM1")
        self.frames_sent -= 1                  # a live-only frame: not in the report
        return [frame]

    # -- one tick ------------------------------------------------------------------
    def _run_tick(self, t: Tick) -> list[can.Message]:
        """Diagnose the tick, then send the messages due on it by the DBC's schedule,
        and the on-change ones whose content changed: the candidates, and DM1 when a
        DTC's state did."""
        prev = self.outputs.candidates if self.outputs is not None else None
        changed = {"DM1": self.diagnose(t),
                   "ECU_CANDIDATES": prev is not None and prev != self.outputs.candidates}
        due = self._due[t.tick % len(self._due)]
        return [self._frame(name) for name, on_change in self._order
                if name in due or (on_change and changed.get(name))]

    def diagnose(self, t: Tick) -> bool:
        """One tick's diagnosis and event memory, without the frames it sends: returns
        whether a DTC's state changed (DM1 is then sent at once)."""
        if self.first_tick is None:
            self.first_tick = t.tick
        self.last_tick = t.tick
        self._comm_lost_by_watchdog = False
        self.outputs = self.diagnoser.step(self.state, t.values, t.usable)
        for listener in self.tick_listeners:
            listener(t.tick, self.outputs)
        changed = False
        if self.nvm is not None and self.first_tick == t.tick:      # once a cycle
            changed |= self.dem.report(NVM_DTC, self.nvm_report["integrity_failed"], t.tick)
        if t.outage_from is not None:           # no tick came for longer than the timeout
            changed |= self.dem.report(COMM_DTC, True, t.outage_from)
        changed |= self.dem.report(COMM_DTC, bool(t.timed_out), t.tick)
        faults = getattr(self.diagnoser, "faults", [])
        valid = 0
        for k, x in enumerate(self.outputs.tests):
            if x.valid:
                valid |= 1 << k
        for i, fault in enumerate(faults):      # a DTC for a single isolated fault
            if self.outputs.candidates == 1 << i:
                changed |= self.dem.report(fault, True, t.tick)
            elif self._tests_of[i] & ~valid == 0:
                changed |= self.dem.report(fault, False, t.tick)   # its tests ran: passed
        if self.nvm is not None and self.dem.revision != self._stored_revision:
            self._store_nvm()
        return changed

    # -- non-volatile memory -------------------------------------------------------
    def _load_nvm(self) -> dict:
        """Begin the cycle from the newest valid copy; none valid with copies on disk:
        the memory starts empty and the integrity DTC fails on the first tick."""
        loaded = self.nvm.load()
        problem, ignored = loaded.problem, []
        if loaded.payload is not None:
            try:
                ignored = self.dem.restore(loaded.payload)
            except ValueError as exc:
                self.dem = Dem(self._dtc_table)
                problem, loaded.source, loaded.payload = f"{loaded.source}: {exc}", None, None
        self._stored_revision = self.dem.revision
        return {"file": str(self.nvm.path), "loaded_from": loaded.source and str(loaded.source),
                "stored_dtcs": len(loaded.payload["dtcs"]) if loaded.payload else 0,
                "problem": problem, "integrity_failed": loaded.payload is None and problem is not None,
                "unknown_dtcs": ignored, "writes": 0, "write_errors": 0, "last_write_error": None}

    def _store_nvm(self) -> None:
        self._stored_revision = self.dem.revision
        try:
            self.nvm.store(self.dem.stored())
        except NvmError as exc:         # the memory lives on in RAM; later changes retry
            self.nvm_report["write_errors"] += 1
            self.nvm_report["last_write_error"] = str(exc)
            return
        self.nvm_report["writes"] += 1

    # -- output frames -------------------------------------------------------------
    def _frame(self, name: str) -> can.Message:
        """The next frame of message ``name``: its content now, the message's counter."""
        counter = self.tx_counter[name]
        self.tx_counter[name] = (counter + 1) & 0x0F
        self.frames_sent += 1
        return can.Message(arbitration_id=self.tx[name].frame_id, is_extended_id=True,
                           timestamp=(self.last_tick or 0) * self.dt,
                           data=self._packers[name](counter, self.last_tick or 0))

    def _packer(self, name: str, values) -> Callable[[int, int], bytes]:
        """Message ``name``'s packer over Packer: f(counter, tick) -> its bytes, of the
        signal values ``values()`` gives."""
        m = self.tx[name]
        return lambda counter, tick: self.packer.pack(m, values(), counter)

    def _status_values(self, name: str) -> dict:
        """An ECU_TEST_STATUS message: valid, alarm and T/J of each of its tests."""
        tests, vals = self.outputs.tests, {}
        for k, (valid, alarm, t_over_j) in self._tests_in[name]:
            t = tests[k] if k < len(tests) else _NO_TEST
            vals[valid], vals[alarm], vals[t_over_j] = int(t.valid), int(t.alarm), t.T_over_J
        return vals

    def _candidates_values(self) -> dict:
        return {"system": self.system, "candidates": self.outputs.candidates,
                "tick": self.last_tick % (1 << 20), "alarmed_tests": self.outputs.alarmed}

    def _health_1_values(self) -> dict:
        r, m = self.com.refused, 0xFFFF
        return {"bad_crc": r["bad_crc"] & m, "bad_counter": r["bad_counter"] & m,
                "bad_dlc": r["bad_dlc"] & m}

    def _health_2_values(self) -> dict:
        r, m = self.com.refused, 0xFFFF
        return {"unknown_id": r["unknown_id"] & m, "out_of_range": r["out_of_range"] & m,
                "timeouts": self.com.timeouts & m}

    def _dm1_values(self) -> dict:
        """J1939-73 DM1: lamps and one active DTC a frame, rotating when several are."""
        active = self.dem.active()
        if self._comm_lost_by_watchdog and COMM_DTC not in {d.name for d in active}:
            active = [self.dem.dtcs[COMM_DTC]] + active
        vals = {"protect_lamp": 0, "red_stop_lamp": 0, "malfunction_lamp": 0,
                "amber_warning_lamp": 1 if active else 0, "flash_lamps": 0xFF,
                "spn_low": 0, "spn_high": 0, "fmi": 0, "occurrence_count": 0,
                "spn_conversion": 0}
        if active:
            d = active[self._dm1_index % len(active)]
            self._dm1_index += 1
            vals.update(spn_low=d.spn & 0xFFFF, spn_high=d.spn >> 16, fmi=d.fmi,
                        occurrence_count=min(max(d.occurrences, 1), 126))
        return vals

    # -- report --------------------------------------------------------------------
    def report(self) -> dict:
        return {
            "system": self.system,
            "ticks": self.com.ticks,
            "first_tick": self.first_tick,
            "last_tick": self.last_tick,
            "frames_sent": self.frames_sent,
            "dtcs": self.dem.summary(self.dt),
            "health": {**self.com.refused, "timeouts": self.com.timeouts,
                       "outages": self.com.outages, "watchdog_events": self.watchdog_events},
            **({"nvm": self.nvm_report} if self.nvm is not None else {}),
        }
