"""Diagnostic event manager: DTCs with ISO 14229-1 status bits and an event memory.

Status bits (ISO 14229-1 DTCStatusMask): 0 testFailed, 1 testFailedThisOperationCycle,
2 pendingDTC, 3 confirmedDTC, 4 testNotCompletedSinceLastClear, 5 testFailedSinceLastClear,
6 testNotCompletedThisOperationCycle, 7 warningIndicatorRequested. One run of the ECU
is one operation cycle. A DTC is confirmed after ``confirm_ticks`` of continuous
failure; once confirmed it stays in history when the failure goes away.
"""

from __future__ import annotations

from dataclasses import dataclass, field

TEST_FAILED, TF_THIS_CYCLE, PENDING, CONFIRMED = 0x01, 0x02, 0x04, 0x08
NOT_COMPLETED_SINCE_CLEAR, FAILED_SINCE_CLEAR, NOT_COMPLETED_THIS_CYCLE, WARNING = 0x10, 0x20, 0x40, 0x80


@dataclass
class Dtc:
    name: str
    uds: int
    spn: int
    fmi: int
    confirm_ticks: int
    description: str
    status: int = NOT_COMPLETED_SINCE_CLEAR | NOT_COMPLETED_THIS_CYCLE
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

    def report(self, name: str, failed: bool, tick: int) -> bool:
        """Result of a monitor at ``tick``; returns True when the DTC's state changed."""
        d = self.dtcs[name]
        before = d.status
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
        return d.status != before and (d.status ^ before) & TEST_FAILED != 0

    def active(self) -> list[Dtc]:
        return [d for d in self.dtcs.values() if d.active]

    def summary(self, tick_period: float) -> list[dict]:
        return [{"name": d.name, "uds": f"{d.uds:06X}", "spn": d.spn, "fmi": d.fmi,
                 "description": d.description, "status": f"0x{d.status:02X}",
                 "occurrences": d.occurrences,
                 "events": [{"tick": t, "time_s": round(t * tick_period, 4), "event": e}
                            for t, e in d.events]}
                for d in self.dtcs.values() if d.events]
