"""Single-fault isolation (spec 4.5.1): the candidates are the intersection of the fault
sets of all alarmed tests; no alarm means no fault. Fault sets are bitmasks read from
the system's decision structure (calibration data), bit i for fault i of the system."""

from __future__ import annotations


def fault_masks(faults: list[str], structure: dict[str, list[str]], tests: list[str]) -> list[int]:
    """Bitmask of each test's fault set, in ``tests`` order."""
    index = {f: i for i, f in enumerate(faults)}
    return [sum(1 << index[f] for f in structure[t]) for t in tests]


def candidates(alarmed: int, masks: list[int], all_faults: int) -> int:
    """``alarmed``: bit k set when test k alarms. Returns the candidate bitmask (0: no fault)."""
    if not alarmed:
        return 0
    c = all_faults
    for k, m in enumerate(masks):
        if alarmed >> k & 1:
            c &= m
    return c


def names(mask: int, faults: list[str]) -> list[str]:
    return [f for i, f in enumerate(faults) if mask >> i & 1]
