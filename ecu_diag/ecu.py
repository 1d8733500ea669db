"""The diagnostic ECU, transport-agnostic: frames in, frames out, a report.

It runs on the tick carried in the plant's frames, never on its own clock, so the
same frames give the same outputs over any bus or from a log. Only the wall-clock
watchdog (armed when frames come at real-time pace) sees silence; its events are
kept apart in ``health``.
"""

from __future__ import annotations

import can

from ecu_diag.calibration_schema import COMM_DTC
from ecu_diag.com import Com, Tick
from ecu_diag.dem import Dem
from ecu_diag.diagnoser import TestResult
from ecu_diag.systems import create as create_system
from truckbus.codec import Encoder
from truckbus.dbc import ECU, messages_from

_NO_TEST = TestResult()         # a status frame's slot beyond the system's tests


class Ecu:
    def __init__(self, db, calibration: dict, system: int, diagnoser=None, com: Com | None = None):
        """``com``: the ECU's Com: a C core's (core.library.com), or a Com that already
        assembled the ticks, shared by several ECUs that are handed them with ``diagnose``
        (bench.loop); by default the ECU has its own Python Com."""
        cc = calibration["com"]
        self.system = system
        self.dt = cc["tick_period"]
        self.status_every = cc["status_every_ticks"]
        self.health_every = cc["health_every_ticks"]
        self.com = com or Com(db, cc["timeout_ticks"])
        self.dem = Dem(calibration["dtc"])
        self.diagnoser = diagnoser or create_system(system, calibration, self.com.signal_bit, self.dt)
        self.tick_listeners: list = []       # called with (tick, outputs) after every tick
        self.state = self.diagnoser.init_state()
        # per fault: the bitmask of the tests that can see it (its tests' results pass it)
        masks = getattr(self.diagnoser, "masks", [])
        self._tests_of = [sum(1 << k for k, m in enumerate(masks) if m >> i & 1)
                          for i in range(len(getattr(self.diagnoser, "faults", [])))]
        tx = messages_from(db, ECU)
        self.tx = {m.name: m for m in tx}
        self.encoder = Encoder(tx)
        self.tx_counter = dict.fromkeys(self.tx, 0)
        self.frames_sent = 0
        self.outputs = None
        self.first_tick = self.last_tick = None
        self._dm1_index = 0
        self.watchdog_events: list[dict] = []
        self._comm_lost_by_watchdog = False

    # -- input ---------------------------------------------------------------------
    def on_frame(self, frame: can.Message) -> list[can.Message]:
        out = []
        for tick in self.com.receive(frame):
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
        return [self._dm1()]

    # -- one tick ------------------------------------------------------------------
    def _run_tick(self, t: Tick) -> list[can.Message]:
        prev = self.outputs.candidates if self.outputs is not None else None
        changed = self.diagnose(t)
        out = []
        if t.tick % self.status_every == 0:
            out += self._status_frames()
            out.append(self._candidates_frame())
        elif prev is not None and prev != self.outputs.candidates:
            out.append(self._candidates_frame())
        if t.tick % self.health_every == 0:
            out += self._health_frames()
            out.append(self._dm1())
        elif changed:
            out.append(self._dm1())
        return out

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
        return changed

    # -- output frames -------------------------------------------------------------
    def _send(self, name: str, values: dict) -> can.Message:
        m = self.tx[name]
        frame = self.encoder.encode(m, values, self.tx_counter[name])
        self.tx_counter[name] = (self.tx_counter[name] + 1) & 0x0F
        frame.timestamp = (self.last_tick or 0) * self.dt
        self.frames_sent += 1
        return frame

    def _status_frames(self) -> list[can.Message]:
        frames = []
        tests = self.outputs.tests
        for n in range(4):
            vals = {}
            for k in (2 * n, 2 * n + 1):
                t = tests[k] if k < len(tests) else _NO_TEST
                vals[f"test{k + 1}_valid"] = int(t.valid)
                vals[f"test{k + 1}_alarm"] = int(t.alarm)
                vals[f"test{k + 1}_T_over_J"] = t.T_over_J
            frames.append(self._send(f"ECU_TEST_STATUS_{n + 1}", vals))
        return frames

    def _candidates_frame(self) -> can.Message:
        return self._send("ECU_CANDIDATES", {"system": self.system,
                                             "candidates": self.outputs.candidates,
                                             "tick": self.last_tick % (1 << 20),
                                             "alarmed_tests": self.outputs.alarmed})

    def _health_frames(self) -> list[can.Message]:
        r = self.com.refused
        m = 0xFFFF
        return [self._send("ECU_HEALTH_1", {"bad_crc": r["bad_crc"] & m,
                                            "bad_counter": r["bad_counter"] & m,
                                            "bad_dlc": r["bad_dlc"] & m}),
                self._send("ECU_HEALTH_2", {"unknown_id": r["unknown_id"] & m,
                                            "out_of_range": r["out_of_range"] & m,
                                            "timeouts": self.com.timeouts & m})]

    def _dm1(self) -> can.Message:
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
        frame = self._send("DM1", vals)
        if self._comm_lost_by_watchdog:
            self.frames_sent -= 1              # a live-only frame: not in the report
        return frame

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
        }
