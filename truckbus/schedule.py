"""A node's transmission schedule, from the DBC, in ticks.

Each message is sent every ``GenMsgCycleTime`` at its ``GenMsgStartDelayTime`` within the
period (AUTOSAR Com's cyclic transmission with a time offset). The ECU's messages have
offsets that put one cyclic frame on each tick of its 100 ms period, so no tick sends a
burst. ``GenMsgSendType`` ``OnChange`` or ``CyclicAndOnChange`` also sends a message when
its content changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from truckbus.dbc import DbcError

ON_CHANGE = ("OnChange", "CyclicAndOnChange")


@dataclass(frozen=True)
class TxSlot:
    message: object         # the cantools message
    period: int             # ticks between cyclic sends
    offset: int             # the tick within the period it is sent on
    on_change: bool         # also sent when its content changes

    def due(self, tick: int) -> bool:
        return (tick - self.offset) % self.period == 0


def _ticks(m, attribute: str, ms: float, tick_period: float) -> int:
    n = round(ms / (1000.0 * tick_period))
    if n < 0 or abs(n * 1000.0 * tick_period - ms) > 1e-6:
        raise DbcError(f"DBC message {m.name}: {attribute} {ms:g} ms is not a whole "
                       f"number of {1000.0 * tick_period:g} ms ticks")
    return n


def tx_schedule(db, messages: list, tick_period: float) -> list[TxSlot]:
    """The slots of ``messages`` (a node's, in DBC order) for ticks of ``tick_period`` s."""
    default = db.dbc.attribute_definitions.get("GenMsgStartDelayTime")
    slots = []
    for m in messages:
        if not m.cycle_time:
            raise DbcError(f"DBC message {m.name}: no GenMsgCycleTime")
        period = _ticks(m, "GenMsgCycleTime", m.cycle_time, tick_period)
        attr = m.dbc.attributes.get("GenMsgStartDelayTime")
        delay = attr.value if attr is not None else (default.default_value if default else 0)
        offset = _ticks(m, "GenMsgStartDelayTime", float(delay or 0), tick_period)
        if period == 0 or offset >= period:
            raise DbcError(f"DBC message {m.name}: GenMsgStartDelayTime {float(delay or 0):g} ms "
                           f"is not within its GenMsgCycleTime {m.cycle_time:g} ms")
        slots.append(TxSlot(m, period, offset, m.send_type in ON_CHANGE))
    return slots


def due_by_phase(slots: list[TxSlot]) -> list[list[TxSlot]]:
    """The slots due on each tick of the schedule's cycle (the periods' least common
    multiple): slot s is due on tick t when s is in the list of t modulo its length."""
    cycle = math.lcm(*(s.period for s in slots)) if slots else 1
    return [[s for s in slots if s.due(t)] for t in range(cycle)]
