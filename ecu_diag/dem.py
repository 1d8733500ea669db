"""Diagnostic event manager: DTCs with ISO 14229-1 status bits and an event memory.

Status bits (ISO 14229-1 DTCStatusMask): 0 testFailed, 1 testFailedThisOperationCycle,
2 pendingDTC, 3 confirmedDTC, 4 testNotCompletedSinceLastClear, 5 testFailedSinceLastClear,
6 testNotCompletedThisOperationCycle, 7 warningIndicatorRequested. One run of the ECU
is one operation cycle. A DTC is confirmed after ``confirm_ticks`` of continuous
failure; once confirmed it stays in history when the failure goes away.

The DTC memory that outlives a cycle (``stored``, kept by ecu_diag.nvm with ``--nvm``):
each DTC's occurrence count and its STORED status bits. A new cycle (``restore``) starts
from them with testFailed and testFailedThisOperationCycle clear and
testNotCompletedThisOperationCycle set, as AUTOSAR Dem does with testFailed not stored.
``revision`` counts the changes of that memory, so it is written only when it changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

TEST_FAILED, TF_THIS_CYCLE, PENDING, CONFIRMED = 0x01, 0x02, 0x04, 0x08
NOT_COMPLETED_SINCE_CLEAR, FAILED_SINCE_CLEAR, NOT_COMPLETED_THIS_CYCLE, WARNING = 0x10, 0x20, 0x40, 0x80
STORED = PENDING | CONFIRMED | NOT_COMPLETED_SINCE_CLEAR | FAILED_SINCE_CLEAR | WARNING
_INITIAL = NOT_COMPLETED_SINCE_CLEAR | NOT_COMPLETED_THIS_CYCLE


@dataclass
class Dtc:
    name: str
    uds: int
    spn: int
    fmi: int
    confirm_ticks: int
    description: str
    status: int = _INITIAL
    occurrences: int = 0
    failing_since: int | None = None
    events: list = field(default_factory=list)    # (tick, "set" | "cleared" | "confirmed")

    @property
    def active(self) -> bool:
        return bool(self.status & TEST_FAILED)


class Dem:
    def __init__(self, table: dict[str, dict]):
        self.dtcs = {name: Dtc(name, d["uds"], d["spn"], d["fmi"], d["confirm_ticks"],
                               d["description"]) for name, d in table.items()}
        self.revision = 0

    def report(self, name: str, failed: bool, tick: int) -> bool:
        """Result of a monitor at ``tick``; returns True when the DTC's state changed."""
        d = self.dtcs[name]
        before = d.status
        if not failed and not before & (TEST_FAILED | NOT_COMPLETED_SINCE_CLEAR
                                        | NOT_COMPLETED_THIS_CYCLE):
            return False                  # passed again: nothing changes
        d.status &= ~(NOT_COMPLETED_SINCE_CLEAR | NOT_COMPLETED_THIS_CYCLE)
        if failed:
            if not d.active:
                d.occurrences += 1
                d.failing_since = tick
                d.events.append((tick, "set"))
            d.status |= TEST_FAILED | TF_THIS_CYCLE | PENDING | FAILED_SINCE_CLEAR
            if not d.status & CONFIRMED and tick - d.failing_since >= d.confirm_ticks:
                d.status |= CONFIRMED | WARNING
                d.events.append((tick, "confirmed"))
        elif d.active:
            d.status &= ~(TEST_FAILED | WARNING)
            d.failing_since = None
            d.events.append((tick, "cleared"))
        if (d.status ^ before) & STORED or (failed and not before & TEST_FAILED):
            self.revision += 1                  # a stored bit or the occurrence count
        return d.status != before and (d.status ^ before) & TEST_FAILED != 0

    def stored(self) -> dict:
        """The memory that outlives the cycle: each DTC's stored bits and occurrences."""
        return {"dtcs": {d.name: {"status": d.status & STORED, "occurrences": d.occurrences}
                         for d in self.dtcs.values()
                         if d.status & STORED != NOT_COMPLETED_SINCE_CLEAR or d.occurrences}}

    def restore(self, stored: dict) -> list[str]:
        """Begin a cycle from a ``stored`` memory; returns the names it holds that this
        calibration has no DTC for (left out). ValueError if it is not such a memory."""
        table = stored.get("dtcs")
        if not isinstance(table, dict):
            raise ValueError("no 'dtcs' table")
        unknown = []
        for name, entry in table.items():
            if name not in self.dtcs:
                unknown.append(name)
                continue
            status, occurrences = (entry.get("status"), entry.get("occurrences")) \
                if isinstance(entry, dict) else (None, None)
            if not (isinstance(status, int) and 0 <= status <= 0xFF and isinstance(occurrences, int)
                    and occurrences >= 0):
                raise ValueError(f"DTC {name}: expected a status byte and an occurrence count")
            d = self.dtcs[name]
            d.status = status & STORED | NOT_COMPLETED_THIS_CYCLE
            d.occurrences = occurrences
        return unknown

    def active(self) -> list[Dtc]:
        return [d for d in self.dtcs.values() if d.active]

    def summary(self, tick_period: float) -> list[dict]:
        return [{"name": d.name, "uds": f"{d.uds:06X}", "spn": d.spn, "fmi": d.fmi,
                 "description": d.description, "status": f"0x{d.status:02X}",
                 "occurrences": d.occurrences,
                 "events": [{"tick": t, "time_s": round(t * tick_period, 4), "event": e}
                            for t, e in d.events]}
                for d in self.dtcs.values() if d.events or d.status & (PENDING | CONFIRMED)]
