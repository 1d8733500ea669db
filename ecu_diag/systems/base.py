"""What every diagnosis system shares: CUSUM over its tests, validity, isolation.

A system computes its residuals and their validity; this base runs the CUSUM of each
test (not updated while invalid or while a message it reads is timed out), the
alarms, and the candidates from the decision structure in the calibration.
"""

from __future__ import annotations

from ecu_diag.calibration import CalibrationError
from ecu_diag.cusum import cusum_step
from ecu_diag.diagnoser import Outputs
from ecu_diag.isolation import candidates, fault_masks


class DiagnosisSystem:
    number = 0
    # test name -> signals it reads (its messages must be usable)
    reads: dict[str, tuple[str, ...]] = {}
    dynamic: tuple[str, ...] = ()        # tests with a differential constraint, (4.3)-(4.7)

    def __init__(self, calibration: dict, signal_message: dict[str, str], dt: float):
        sc = calibration[f"system{self.number}"]
        self.faults: list[str] = sc["faults"]
        self.test_names = list(sc["tests"])
        self.n_tests = len(self.test_names)
        tests = sc["tests"]
        self.structure = {t: tests[t]["faults"] for t in self.test_names}
        self.masks = fault_masks(self.faults, self.structure, self.test_names)
        self.all_faults = (1 << len(self.faults)) - 1
        missing = [t for t in self.test_names if "nu" not in tests[t] or "J" not in tests[t]]
        if missing:
            raise CalibrationError(f"calibration: system{self.number} tests {', '.join(missing)} "
                                   f"have no nu and J; run ecu-diag calibrate --system {self.number}")
        self.nu = [float(tests[t]["nu"]) for t in self.test_names]
        self.J = [float(tests[t]["J"]) for t in self.test_names]
        self.needs = [frozenset(signal_message[s] for s in self.reads[t]) for t in self.test_names]
        self.model = calibration["model"]
        self.dt = dt

    def init_state(self) -> dict:
        return {"T": [0.0] * self.n_tests, "r": [0.0] * self.n_tests,
                "valid": [False] * self.n_tests, **self.init_residual_state()}

    def init_residual_state(self) -> dict:
        return {}

    def residuals(self, state: dict, x: dict[str, float], usable: frozenset[str]
                  ) -> tuple[list[float], list[bool]]:
        raise NotImplementedError

    def dynamic_usable(self, usable: frozenset[str]) -> bool:
        """All messages the dynamic tests read are fresh (else they re-initialise)."""
        return all(self.needs[self.test_names.index(t)] <= usable for t in self.dynamic)

    def step(self, state: dict, x: dict[str, float], usable: frozenset[str]) -> Outputs:
        r, valid = self.residuals(state, x, usable)
        T, alarmed, tests = state["T"], 0, []
        for k in range(self.n_tests):
            ok = valid[k] and self.needs[k] <= usable
            if ok:
                T[k] = cusum_step(T[k], r[k], self.nu[k])
            alarm = T[k] > self.J[k]
            if alarm:
                alarmed |= 1 << k
            state["r"][k], state["valid"][k] = r[k], ok
            tests.append({"valid": ok, "alarm": alarm, "T_over_J": T[k] / self.J[k],
                          "r": r[k], "T": T[k]})
        return Outputs(tests, candidates(alarmed, self.masks, self.all_faults), alarmed)
