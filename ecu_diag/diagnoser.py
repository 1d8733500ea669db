"""The diagnoser slot: ``step(state, inputs) -> outputs`` once per tick.

The diagnosis systems of the next release plug in here. ``PassThrough`` runs no test:
it hands on the decoded tick and reports an empty candidate set ("no fault").
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Outputs:
    tests: list[dict] = field(default_factory=list)   # per test: valid, alarm, T_over_J
    candidates: int = 0                               # bit i: fault i may explain the alarms
    alarmed: int = 0                                  # bit i: test i+1 alarms


class PassThrough:
    n_tests = 0

    def init_state(self) -> dict:
        return {}

    def step(self, state: dict, inputs: dict[str, float], usable: frozenset[str]) -> Outputs:
        return Outputs()
