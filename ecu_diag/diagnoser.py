"""What a diagnosis system hands the ECU each tick (``step(state, inputs, usable)``)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Outputs:
    tests: list[dict] = field(default_factory=list)   # per test: valid, alarm, T_over_J, r, T
    candidates: int = 0                               # bit i: fault i may explain the alarms
    alarmed: int = 0                                  # bit i: test i+1 alarms
    gear: int = 0                                     # the gear nu was scheduled on
