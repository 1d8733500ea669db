"""What a diagnosis system hands the ECU each tick (``step(state, inputs, usable)``).

A system owns one ``Outputs`` and writes it in place every tick, as the C core writes
its ``diag_outputs_t``: a caller that keeps a tick's results copies them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(slots=True)
class TestResult:
    """One test's results of a tick; the C core's diag_test_result_t, field for field."""
    valid: bool = False
    alarm: bool = False
    r: float = 0.0            # the residual, low-passed where the calibration says [its unit]
    T: float = 0.0            # the CUSUM [r's unit]
    T_over_J: float = 0.0     # T / J [-]
    bound: float = 0.0        # what the parameter bounds can put into r (robust systems)


@dataclass(slots=True)
class Outputs:
    tests: list[TestResult]   # per enabled test, in the calibration's order
    candidates: int = 0       # bit i: fault i may explain the alarms
    alarmed: int = 0          # bit k: test k alarms
    gear: int = 0             # the gear nu was scheduled on
