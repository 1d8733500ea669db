"""The diagnostic ECU, transport-agnostic: frames in, frames out, a report.

It runs on the tick carried in the plant's frames, never on its own clock, so the
same frames give the same outputs over any bus or from a log. Only the wall-clock
watchdog (armed when frames come at real-time pace) sees silence: U0100 fails at the
last tick diagnosed, in the event memory, DM1 and 0x19 alike, and the event is listed
in ``health``; a replay sees the same silence in the log's timestamps (Ecu.lose_comm).
"""

from __future__ import annotations

import bisect
import copy
import functools
import heapq
import json
import re
import zlib
from collections.abc import Callable
from importlib import metadata

import can

from ecu_diag.calibration_schema import COMM_DTC, NVM_DTC
from ecu_diag.com import Com, Tick
from ecu_diag.dem import CONFIRMED, FDC_MAX, FDC_MIN, Dem
from ecu_diag.diagnoser import Outputs, TestResult
from ecu_diag.j1939 import DTC_SIGNALS, PGN_DM1, J1939Diag, dtc_values
from ecu_diag.nvm import Nvm, NvmError
from ecu_diag.systems import create as create_system
from truckbus.dbc import ECU, DbcError, messages_from
from truckbus.diag import SNAPSHOT_SIGNALS
from truckbus.packer import LayoutError, Packer
from truckbus.schedule import due_by_phase, tx_schedule

_NO_TEST = TestResult()         # a status frame's slot beyond the system's tests
# the signals of a tick a freeze frame reads (Ecu._snapshot)
SNAPSHOT_READS = (*SNAPSHOT_SIGNALS.values(), "w_w", "gear")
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


def _software_version() -> str:
    try:
        return metadata.version("hybrid-truck-diag")
    except metadata.PackageNotFoundError:       # run from a checkout that is not installed
        return "unknown"


class Ecu:
    def __init__(self, db, calibration: dict, system: int, diagnoser=None, com: Com | None = None,
                 packed: dict | None = None, nvm: Nvm | None = None):
        """``com``: the ECU's Com: a C core's (core.library.com), or a Com that already
        assembled the ticks, shared by several ECUs that are handed them with ``diagnose``
        (bench.loop); by default the ECU has its own Python Com. ``packed``: messages a C
        core packs itself, by name (core.library.ecu). ``nvm``: where the DTC memory
        outlives the run (ecu_diag.nvm); the run begins a new operation cycle from it."""
        cc = self.com_calibration = calibration["com"]
        self.system = system
        self.dt = cc["tick_period"]
        self.com = com or Com(db, cc["timeout_ticks"])
        self._dtc_table, self._dem_config = calibration["dtc"], calibration.get("dem")
        self.dem = Dem(self._dtc_table, self._dem_config)
        self._r_w = calibration["model"]["driveline"]["r_w"]
        self.calibration_id = zlib.crc32(json.dumps(calibration, sort_keys=True).encode())
        self.software_version = _software_version()
        self.nvm = nvm
        # the security access's wrong keys and whether their delay runs (ecu_diag.uds)
        self.security = {"failed_keys": 0, "delay": False}
        self.nvm_report = self._load_nvm() if nvm is not None else None
        self.diagnoser = diagnoser or create_system(system, calibration, self.com.signal_bit, self.dt)
        self._calibrated_J = list(getattr(self.diagnoser, "J", ()))   # a stand-in may have none
        self.tick_listeners: list = []       # called with (tick, outputs) after every tick
        self.state = self.diagnoser.init_state()
        # per fault: the bitmask of the tests that can see it (its tests' results pass it)
        masks = getattr(self.diagnoser, "masks", [])
        faults = getattr(self.diagnoser, "faults", [])
        self._tests_of = [sum(1 << k for k, m in enumerate(masks) if m >> i & 1)
                          for i in range(len(faults))]
        # the events of event_reports, bit e for events[e]: U0100, then a DTC per fault
        self.events = [COMM_DTC, *faults]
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
        self.j1939 = J1939Diag(db, self.dt)
        self.tx_counter = dict.fromkeys(self.tx, 0)
        self.frames_sent = 0
        self.outputs = None
        self.first_tick = self.last_tick = None
        self._values = None                  # the last tick's values, for freeze frames
        self._own_tick = None                # the ECU's own clock while the plant is silent
        self.own_clock_frames = 0
        self.watchdog_events: list[dict] = []
        self._comm_lost_by_watchdog = False

    # -- input ---------------------------------------------------------------------
    def on_frame(self, frame: can.Message) -> list[can.Message]:
        return self.on_frames([frame])

    def on_frames(self, frames: list[can.Message]) -> list[can.Message]:
        """Frames received in a burst, in order: the frames to send for the ticks they
        complete and the answers to J1939 requests (the same as frame by frame)."""
        out, plant = [], []
        for f in frames:
            if self.j1939.is_request(f):
                for tick in self.com.receive_frames(plant):
                    out += self._run_tick(tick)
                plant = []
                out += self._request(f)
            else:
                plant.append(f)
        for tick in self.com.receive_frames(plant):
            out += self._run_tick(tick)
        return out

    def _request(self, frame: can.Message) -> list[can.Message]:
        """A J1939 Request: DM1 now, or J1939Diag's answer (DM2, DM11's clear and ACK)."""
        if self.j1939.requested(frame) == PGN_DM1:
            return self._dm1()
        out = self._counted(self.j1939.on_request(frame, self._now(), self.dem,
                                                  self._lamps(self.dem.active())))
        self.store_now()                        # a DM11 clear
        return out

    def _now(self) -> int:
        """The tick the ECU is on: the last diagnosed, or its own clock's while silent."""
        return self._own_tick if self._own_tick is not None else self.last_tick or 0

    def _counted(self, frames: list[can.Message]) -> list[can.Message]:
        self.frames_sent += len(frames)
        return frames

    def finish(self) -> list[can.Message]:
        out = []
        for tick in self.com.flush():
            out += self._run_tick(tick)
        return out

    def lose_comm(self, silent_s: float) -> bool:
        """The wall-clock watchdog saw no plant frame for ``silent_s`` (real-time runs
        only; a replay, in the log's timestamps): U0100 fails once, at the last tick
        diagnosed, as an outage's gap of ticks fails it, with that tick's freeze frame.
        The event memory, DM1 and 0x19 show it alike; the next tick passes it again.
        The event is listed in the report's health. Returns whether this silence is new."""
        if self._comm_lost_by_watchdog or self.last_tick is None:
            return False
        self._comm_lost_by_watchdog = True
        self.watchdog_events.append({"after_tick": self.last_tick, "silent_s": round(silent_s, 4)})
        self.dem.report(COMM_DTC, True, self.last_tick, self._snapshot)
        self._store_if_changed()
        return True

    def on_silence(self, silent_s: float) -> list[can.Message]:
        """lose_comm, live: and DM1 at once, on the ECU's own clock."""
        return self._own_frames(self._dm1()) if self.lose_comm(silent_s) else []

    def own_tick(self, elapsed: int) -> list[can.Message]:
        """The plant is silent (real-time runs only), ``elapsed`` ticks of wall-clock time
        after the last tick: the ECU's own clock sends what the schedule has due on that
        tick, with the content the messages last had, as AUTOSAR Com sends a cyclic I-PDU;
        the candidates frame's tick stays the last one diagnosed. These live-only frames
        are counted apart from frames_sent."""
        if self.last_tick is None:
            return []
        self._own_tick = self.last_tick + elapsed
        return self._own_frames(self._due_frames(self._own_tick, {}))

    def _own_frames(self, frames: list[can.Message]) -> list[can.Message]:
        self.frames_sent -= len(frames)
        self.own_clock_frames += len(frames)
        return frames

    # -- one tick ------------------------------------------------------------------
    def _run_tick(self, t: Tick) -> list[can.Message]:
        """Diagnose the tick, then send the messages due on it by the DBC's schedule,
        and the on-change ones whose content changed: the candidates, and DM1 when a
        DTC's state did."""
        prev = self.outputs.candidates if self.outputs is not None else None
        changed = {"DM1": self.diagnose(t),
                   "ECU_CANDIDATES": prev is not None and prev != self.outputs.candidates}
        self._own_tick = None
        return self._due_frames(t.tick, changed)

    def _due_frames(self, tick: int, changed: dict) -> list[can.Message]:
        """The frames due on ``tick`` by the schedule, or on a change, and the J1939
        transport's packets due then."""
        due, out = self._due[tick % len(self._due)], []
        for name, on_change in self._order:
            if name in due or (on_change and changed.get(name)):
                out += self._dm1() if name == "DM1" else [self._frame(name)]
        return out + self._counted(self.j1939.due(tick))

    def _dm1(self) -> list[can.Message]:
        """DM1: one frame of the DBC for no or one active DTC, else a J1939-21 BAM."""
        active = self.dem.active()
        if len(active) > 1:
            return self._counted(self.j1939.dm1(active, self._lamps(active), self._now(),
                                                self.dem.occurrences) or [])
        return [self._frame("DM1")]

    def diagnose(self, t: Tick) -> bool:
        """One tick's diagnosis and event memory, without the frames it sends: returns
        whether a DTC's state changed (DM1 is then sent at once)."""
        if self.first_tick is None:
            self.first_tick = t.tick
        self.last_tick = t.tick
        self._comm_lost_by_watchdog = False
        self._values = t.values
        self.outputs = self.diagnoser.step(self.state, t.values, t.usable)
        for listener in self.tick_listeners:
            listener(t.tick, self.outputs)
        return self._report(t.tick, *self.event_reports(bool(t.timed_out), self.outputs),
                            t.outage_from)

    def event_reports(self, timed_out: bool, o: Outputs) -> tuple[int, int]:
        """A tick's event reports, bit e for event e of ``events``: (failed, passed), neither
        bit where the event is not reported (the C core's run.h, bit for bit). U0100 fails
        while a message is timed out and passes otherwise; a fault's event fails when the
        candidates are that fault alone, and passes when every test that can see it was
        valid (its tests ran and did not isolate it)."""
        failed, passed = (1, 0) if timed_out else (0, 1)
        valid = 0
        for k, x in enumerate(o.tests):
            if x.valid:
                valid |= 1 << k
        for i, tests in enumerate(self._tests_of):
            if o.candidates == 1 << i:
                failed |= 2 << i
            elif tests & ~valid == 0:
                passed |= 2 << i
        return failed, passed

    def _report(self, tick: int, failed: int, passed: int, outage_from: int | None) -> bool:
        """Hand a tick's event reports to the event memory; True when a DTC's state changed."""
        changed = False
        if self.nvm is not None and self.first_tick == tick:         # once a cycle
            changed |= self.dem.report(NVM_DTC, self.nvm_report["integrity_failed"], tick,
                                       self._snapshot)
        if outage_from is not None:             # no tick came for longer than the timeout
            changed |= self.dem.report(COMM_DTC, True, outage_from, self._snapshot)
        for e, name in enumerate(self.events):
            if failed >> e & 1:
                changed |= self.dem.report(name, True, tick, self._snapshot)
            elif passed >> e & 1:
                changed |= self.dem.report(name, False, tick)
        self._store_if_changed()
        return changed

    def _store_if_changed(self) -> None:
        if self.nvm is not None and self.dem.revision != self._stored_revision:
            self._store_nvm()

    def replay_reports(self, run) -> None:
        """The event memory of a whole run from its ticks' event reports, as diagnose
        builds it tick by tick (the C core's run_records gives them, ecu_diag.core.run).
        ``run`` holds, for tick i of the run: ``tick[i]``, ``failed[i]`` and ``passed[i]``
        (event_reports'), ``outage_from[i]`` (< 0: none) and ``values(i)`` (what a freeze
        frame reads); and ``runs[e]``, event e's runs of equal reports as (first tick,
        kind: 1 failed, -1 passed, 0 not reported), U0100's also split at each outage.

        Only the ticks where a report can change the memory are handed on (to _report,
        with every event's report of the tick). A DTC's counter reaches its end in
        ``up`` failed or ``down`` passed reports in a row (Dem.report's debounce), the
        other direction's reports in between starting it again. So of a run of failures
        the reports up to the counter's end count, and its first (a DTC failing
        unconfirmed is confirmed on the first failed report from its confirmation tick,
        which is also handed on while the run lasts); of a run of passes those up to the
        counter's end since the last failure. Any other report changes nothing, whatever
        the other events did: a passed DTC at the counter's end stays there, a failing
        one is only confirmed, and displacement takes no failing entry."""
        ticks, n = run.tick, len(run.tick)
        if n == 0:
            return
        dtcs = [self.dem.dtcs[name] for name in self.events]
        outages = {i for i, _ in run.runs[0] if run.outage_from[i] >= 0}
        due = {0} | outages
        for e, (d, starts) in enumerate(zip(dtcs, run.runs)):
            up, down = -(-FDC_MAX // d.step_up), -(-(-FDC_MIN) // d.step_down)
            fails = passes = 0               # reports in a row of each direction so far
            for k, (i, kind) in enumerate(starts):
                end = starts[k + 1][0] if k + 1 < len(starts) else n
                if e == 0 and i in outages:  # an outage: U0100 failed before the tick's report
                    fails, passes = fails + 1, 0
                if kind > 0:
                    due.update(range(i, min(end, i + max(1, up - fails))))
                    fails, passes = fails + end - i, 0
                elif kind < 0:
                    due.update(range(i, min(end, i + max(0, down - passes))))
                    fails, passes = 0, passes + end - i
        due = sorted(due)                    # a sorted list is a heap
        if self.first_tick is None:
            self.first_tick = int(ticks[0])
        last = -1
        while due:
            i = heapq.heappop(due)
            if i == last:
                continue
            last = i
            self.last_tick, self._values = int(ticks[i]), run.values(i)
            outage = int(run.outage_from[i])
            self._report(self.last_tick, int(run.failed[i]), int(run.passed[i]),
                         outage if outage >= 0 else None)
            for d in dtcs:                      # a failing DTC's confirmation, when it comes
                if d.active and not d.status & CONFIRMED and d.name in self.dem.entries:
                    j = bisect.bisect_left(ticks, d.failing_since + d.confirm_ticks, i + 1)
                    if j < n:
                        heapq.heappush(due, j)
        self.last_tick, self._values = int(ticks[-1]), run.values(n - 1)

    # -- non-volatile memory -------------------------------------------------------
    def _load_nvm(self) -> dict:
        """Begin the cycle from the newest valid copy, one whose payload is an event
        memory (Dem.restore on a scratch memory checks it); none valid with copies on disk:
        the memory starts empty and the integrity DTC fails on the first tick. A copy that
        cannot be read refuses the start (NvmError)."""
        def check(payload: dict) -> None:
            _security(payload)
            try:
                Dem(self._dtc_table, self._dem_config).restore(copy.deepcopy(payload))
            except (TypeError, KeyError, AttributeError, OverflowError) as exc:
                raise ValueError(f"not an event memory ({type(exc).__name__})") from None

        loaded = self.nvm.load(check)
        problem = loaded.problem
        ignored = self.dem.restore(loaded.payload) if loaded.payload is not None else []
        if loaded.payload is not None:
            self.security = _security(loaded.payload)
        self._stored_revision = self.dem.revision
        return {"file": str(self.nvm.path), "loaded_from": loaded.source and str(loaded.source),
                "entries": len(loaded.payload.get("entries", [])) if loaded.payload else 0,
                "problem": problem, "integrity_failed": loaded.payload is None and problem is not None,
                "unknown_dtcs": ignored, "writes": 0, "unchanged": 0, "write_errors": 0,
                "last_write_error": None}

    def _store_nvm(self) -> bool:
        self._stored_revision = self.dem.revision
        try:
            written = self.nvm.store({**self.dem.stored(), "security": self.security})
        except NvmError as exc:         # the memory lives on in RAM; later changes retry
            self.nvm_report["write_errors"] += 1
            self.nvm_report["last_write_error"] = str(exc)
            return False
        self.nvm_report["writes"] += written
        self.nvm_report["unchanged"] += not written
        return True

    def store_now(self) -> bool:
        """Write the memory now if it changed (after a tester's clear or reset); False if
        the write failed."""
        if self.nvm is None or self.dem.revision == self._stored_revision:
            return True
        return self._store_nvm()

    # -- what a tester asks for (ecu_diag.uds) -------------------------------------
    def hard_reset(self) -> None:
        """UDS 0x11 hardReset: a new operation cycle, with the calibrated thresholds
        (a tester's 0x2E lasts until the next hard reset)."""
        for k, J in enumerate(self._calibrated_J):
            self.diagnoser.set_threshold(k, J)
        self.dem.start_cycle()
        self.store_now()

    @property
    def n_tests(self) -> int:
        return self.diagnoser.n_tests

    def thresholds(self) -> list[float]:
        return list(self.diagnoser.J)

    def record_security(self, failed_keys: int, delay: bool) -> None:
        """The security access's count of wrong keys and whether their delay runs, kept
        with the DTC memory (written at once with ``--nvm``), so that neither a reset nor
        a restart clears them."""
        new = {"failed_keys": failed_keys, "delay": delay}
        if new != self.security:
            self.security = new
            if self.nvm is not None:
                self._store_nvm()

    # a tester's threshold: within a tenth to ten times the calibrated one (docs/uds.md)
    THRESHOLD_RANGE = (0.1, 10.0)

    def threshold_range(self, k: int) -> tuple[float, float]:
        """The thresholds of test k a tester may write: THRESHOLD_RANGE times its
        calibrated J."""
        J = self._calibrated_J[k]
        return J * self.THRESHOLD_RANGE[0], J * self.THRESHOLD_RANGE[1]

    def set_threshold(self, k: int, J: float) -> None:
        self.diagnoser.set_threshold(k, J)

    def _snapshot(self) -> dict:
        """The freeze frame of the tick being diagnosed (truckbus.diag.SNAPSHOT)."""
        v, tick = self._values, self.last_tick
        return {**{field: float(v[signal]) for field, signal in SNAPSHOT_SIGNALS.items()},
                # km/h, not below 0: the truck does not reverse here, and a reading below 0
                # is the wheel speed's noise at a standstill
                "vehicle_speed": max(0.0, float(v["w_w"]) * self._r_w * 3.6), "gear": int(v["gear"]),
                "tick": tick, "time": tick * self.dt}

    # -- output frames -------------------------------------------------------------
    def _frame(self, name: str) -> can.Message:
        """The next frame of message ``name``: its content now, the message's counter."""
        counter = self.tx_counter[name]
        self.skip_counter(name)
        self.frames_sent += 1
        return can.Message(arbitration_id=self.tx[name].frame_id, is_extended_id=True,
                           timestamp=(self.last_tick or 0) * self.dt,
                           data=self._packers[name](counter, self.last_tick or 0))

    def skip_counter(self, name: str) -> None:
        """Message ``name``'s alive counter moves on as if a frame went (replay: a frame
        the live ECU sent on its own clock)."""
        self.tx_counter[name] = (self.tx_counter[name] + 1) & 0x0F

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


    @staticmethod
    def _lamps(active: list) -> dict:
        return {"protect_lamp": 0, "red_stop_lamp": 0, "malfunction_lamp": 0,
                "amber_warning_lamp": 1 if active else 0, "flash_lamps": 0xFF}

    def _dm1_values(self) -> dict:
        """J1939-73 DM1 in one frame: the lamps and the active DTC, if there is one (more
        go by J1939Diag's BAM)."""
        active = self.dem.active()
        vals = {**self._lamps(active), **dict.fromkeys(DTC_SIGNALS, 0)}
        if active:
            vals.update(dtc_values(active[0], self.dem.occurrences(active[0].name)))
        return vals

    # -- report --------------------------------------------------------------------
    def report(self) -> dict:
        return {
            "system": self.system,
            "ticks": self.com.ticks,
            "first_tick": self.first_tick,
            "last_tick": self.last_tick,
            "frames_sent": self.frames_sent,
            "own_clock_frames": self.own_clock_frames,
            "dtcs": self.dem.summary(self.dt),
            "health": {**self.com.refused, "timeouts": self.com.timeouts,
                       "outages": self.com.outages, "watchdog_events": self.watchdog_events,
                       "memory_overflows": self.dem.overflows,
                       "j1939_malformed_requests": self.j1939.malformed},
            **({"nvm": self.nvm_report} if self.nvm is not None else {}),
        }


def _security(payload: dict) -> dict:
    """The security record of a stored memory (none in an older one); ValueError if it is
    not one."""
    sec = payload.get("security", {"failed_keys": 0, "delay": False})
    if not (isinstance(sec, dict) and set(sec) == {"failed_keys", "delay"}
            and type(sec["failed_keys"]) is int and 0 <= sec["failed_keys"] < 256
            and type(sec["delay"]) is bool):
        raise ValueError("security: expected failed_keys (0..255) and delay (true or false)")
    return dict(sec)

