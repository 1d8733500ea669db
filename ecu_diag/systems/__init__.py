"""The diagnosis systems of spec 4.4-4.5, each ``step(state, inputs, usable) -> Outputs``."""

from __future__ import annotations


class SystemNotBuilt(ValueError):
    """The requested diagnosis system is not in this release."""


def create(system: int, calibration: dict, signal_bit: dict[str, int], dt: float):
    """``signal_bit``: each signal's message as a usable-message bit (ecu_diag.com.signal_bits)."""
    if system == 1:
        from ecu_diag.systems.system1 import System1
        return System1(calibration, signal_bit, dt)
    if system == 2:
        from ecu_diag.systems.system2 import System2
        return System2(calibration, signal_bit, dt)
    if system == 3:
        from ecu_diag.systems.system3 import System3
        return System3(calibration, signal_bit, dt)
    raise SystemNotBuilt(f"--system {system}: no diagnosis system {system}; available: 1, 2, 3")
