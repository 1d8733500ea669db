"""What every diagnosis system shares: CUSUM over its tests, validity, isolation.

A system computes its residuals and their validity; this base runs the CUSUM of each
test (not updated while invalid or while a message it reads is timed out), the
alarms, and the candidates from the decision structure in the calibration.

Choices beyond the spec, all calibration data:
- nu is scheduled on the selected gear (a table of n_gears + 1 entries, index 0 for no
  gear): the noise of a residual that uses w_em = u_em u_gb w_gb,sens grows with u_gb.
- `lowpass_tau_s` of a test: its residual goes through 1/(tau p + 1) over its valid
  ticks before the CUSUM (restarted on the residual when the test becomes valid); the
  outputs' r is the filtered one, the one the CUSUM and the calibration see.
- `latch_alarms`: a test that has alarmed stays alarmed for the rest of the operation
  cycle (ISO 14229-1 testFailedThisOperationCycle), so a fault that is seen only while
  the EM works is not forgotten while it idles. T itself is the spec's CUSUM.
- `exoneration` (robust systems only): a test that stays silent after the first alarm,
  while its residual stays below what a fault of at least the stated size would make,
  clears that fault from the candidates (docs/robustness.md). The evidence is a shadow
  CUSUM of |d| - |r| - nu - bound, d the residual change such a fault makes: with the
  fault there and the plant within model.bounds, |r| >= |d| - bound - |noise|, so the
  shadow sums no more than the noise a fault-free test sums (which nu and J are set for);
  with the fault absent, it grows by about |d| - nu - bound a tick.
"""

from __future__ import annotations

from ecu_diag.calibration import CalibrationError
from ecu_diag.driveline import Driveline, ResidualFilter, Validity
from ecu_diag.cusum import cusum_step
from ecu_diag.diagnoser import Outputs
from ecu_diag.isolation import candidates, fault_masks
from ecu_diag.truck_model import filter_gain


class DiagnosisSystem:
    number = 0
    # test name -> signals it reads (its messages must be usable)
    reads: dict[str, tuple[str, ...]] = {}
    dynamic: tuple[str, ...] = ()        # tests with a differential constraint, (4.3)-(4.7)
    # (test, fault) pairs whose residual change fault_effect knows: what exoneration may use
    effects: frozenset[tuple[str, str]] = frozenset()

    def __init__(self, calibration: dict, signal_message: dict[str, str], dt: float):
        sc = calibration[f"system{self.number}"]
        self.faults: list[str] = sc["faults"]
        tests = sc["tests"]
        # a test with `enabled = false` in the calibration is not run (an extra test's switch)
        self.test_names = [t for t in tests if tests[t].get("enabled", True)]
        self.n_tests = len(self.test_names)
        order = list(self.reads)                 # the order residuals() returns its tests in
        unknown = [t for t in self.test_names if t not in order]
        if unknown:
            raise CalibrationError(f"calibration: system{self.number} has no test {', '.join(unknown)}")
        self._pick = [order.index(t) for t in self.test_names]
        self.structure = {t: tests[t]["faults"] for t in self.test_names}
        self.masks = fault_masks(self.faults, self.structure, self.test_names)
        self.all_faults = (1 << len(self.faults)) - 1
        self.n_gears = len(calibration["model"]["ratios"])
        # robust: each test's CUSUM also absorbs the bound of what the parameter bounds of
        # model.bounds can put into its residual (the residuals' ``bounds``), with nu and J
        # of its own calibration on the design set; not robust: the spec's tests
        self.robust = bool(sc.get("robust", False))
        nu_key, J_key = ("nu_robust", "J_robust") if self.robust else ("nu", "J")
        missing = [t for t in self.test_names if nu_key not in tests[t] or J_key not in tests[t]]
        if missing:
            raise CalibrationError(f"calibration: system{self.number} tests {', '.join(missing)} "
                                   f"have no {nu_key} and {J_key}; run ecu-diag calibrate "
                                   f"--system {self.number}")
        self.nu = [self.gear_table(tests[t][nu_key]) for t in self.test_names]
        self.J = [float(tests[t][J_key]) for t in self.test_names]
        bounds = calibration["model"].get("bounds", {}) if self.robust else {}
        # relative bounds of the plant's parameters about the model's [-]
        self.d_R, self.d_ki = bounds.get("R_em", 0.0), bounds.get("k_i", 0.0)
        self.d_ka, self.d_Ri = bounds.get("k_a", 0.0), bounds.get("R_i", 0.0)
        # the truck's mass and rolling resistance [-] and the road's grade |sin theta| [-]:
        # what no bus signal carries, in the dynamic tests' wheel-torque balance (4.2)
        self.d_m, self.d_Cr = bounds.get("m", 0.0), bounds.get("C_r", 0.0)
        self.grade = bounds.get("grade", 0.0)
        self.r_gain = [filter_gain(dt, tests[t]["lowpass_tau_s"]) if tests[t].get("lowpass_tau_s", 0.0) > 0.0
                       else 1.0 for t in self.test_names]
        self.latch = bool(sc.get("latch_alarms", False))
        # (test index, its name, fault, fault bit, the fault size assumed) per exonerated fault
        ex = sc.get("exoneration", {}) if self.robust else {}
        self.kappa = ex.get("kappa", 0.0)
        self.exoneration = []
        # a test left out (enabled = false) exonerates nothing
        for f, e in ((f, e) for f, e in ex.items() if f != "kappa" and e["test"] in self.test_names):
            if (e["test"], f) not in self.effects:
                raise CalibrationError(f"calibration: system{self.number}.exoneration.{f}: "
                                       f"system{self.number} does not exonerate {f} by {e['test']}"
                                       f" (it can: {', '.join(f'{f2} by {t}' for t, f2 in sorted(self.effects))})")
            self.exoneration.append((self.test_names.index(e["test"]), e["test"], f,
                                     1 << self.faults.index(f), float(e["size"])))
        self.needs = [frozenset(signal_message[s] for s in self.reads[t]) for t in self.test_names]
        self.dynamic_needs = frozenset().union(*(n for t, n in zip(self.test_names, self.needs)
                                                 if t in self.dynamic))
        self.model = m = calibration["model"]
        self.dt = dt
        # the EM and battery constants every system's models use
        self.k_i, self.k_a, self.R = m["k_i"], m["k_a"], m["R_em"]
        self.u_em, self.ratios = m["u_em"], m["ratios"]
        self.n, self.R_i = m["n_cells"], m["R_i"]
        self.R_pack = self.n * self.R_i
        self.soc_tab, self.uoc_tab, self.U_min = m["soc_table"], m["U_oc_table"], m["U_batt_min"]
        self.I_max = m["I_batt_max"]
        self.aU = filter_gain(dt, m["tau_U"])
        if self.dynamic:
            self.dl = Driveline(m)
            self.rf = ResidualFilter(sc["alpha"], dt, sc["input_tau_s"])
            self.validity = Validity(dt, sc["engaged_delay_s"], sc["cusum_holdoff_s"])
            self.a_lp = filter_gain(dt, sc["reinit_tau_s"])
            self.a_in = self.rf.g
            self.U_filt_min = sc["U_filt_min"]

    def gear_table(self, nu) -> list[float]:
        # a number or a table of n_gears + 1 (load_calibration checked which)
        if isinstance(nu, (int, float)):
            return [float(nu)] * (self.n_gears + 1)
        return [float(v) for v in nu]

    def init_state(self) -> dict:
        # r, its bound and valid are also the previous tick's: a residual's low-pass restarts
        # on becoming valid
        return {"T": [0.0] * self.n_tests, "r": [0.0] * self.n_tests,
                "bound": [0.0] * self.n_tests, "valid": [False] * self.n_tests, "failed": 0,
                "shadow": [0.0] * len(self.exoneration), "exonerated": 0,
                "gear_cmd": None, "gear": 0, **self.init_residual_state()}

    def init_residual_state(self) -> dict:
        return {}

    def residuals(self, state: dict, x: dict[str, float], usable: frozenset[str]
                  ) -> tuple[list[float], list[bool]]:
        raise NotImplementedError

    def bounds(self, state: dict, x: dict[str, float]) -> list[float]:
        """Each residual's bound [its unit] of what the parameter bounds (model.bounds) can
        put into it on this tick, in the order of ``reads``; called after ``residuals``,
        whose values of the tick it may read from ``state``. Zero where not robust."""
        return [0.0] * len(self.reads)

    def fault_effect(self, test: str, fault: str, size: float, s: dict, x: dict[str, float]) -> float:
        """The change of ``test``'s residual [its unit] on this tick that ``fault`` of
        ``size`` would make, for the pairs of ``effects``; called after ``residuals``."""
        raise NotImplementedError

    def exonerate(self, state: dict, x: dict[str, float], alarmed: int, gear: int) -> int:
        """The faults cleared on this tick (a bitmask): after the first alarm, each
        exoneration's shadow CUSUM runs on its test's valid ticks, with the test's
        (filtered) r and bound of the tick, and its fault is cleared once the shadow passes
        kappa J while the test has not alarmed. An alarm of the test takes the clearing
        back and restarts its evidence; no alarm (latch off) starts everything again."""
        shadow = state["shadow"]
        if not alarmed:
            for j in range(len(shadow)):
                shadow[j] = 0.0
            state["exonerated"] = 0
            return 0
        cleared = 0
        for j, (k, test, fault, bit, size) in enumerate(self.exoneration):
            if alarmed >> k & 1:
                shadow[j] = 0.0
                state["exonerated"] &= ~(1 << j)
                continue
            if state["valid"][k] and not state["exonerated"] >> j & 1:
                d = abs(self.fault_effect(test, fault, size, state, x))
                e = state["shadow"][j] + d - abs(state["r"][k]) - self.nu[k][gear] - state["bound"][k]
                state["shadow"][j] = e if e > 0.0 else 0.0
                if state["shadow"][j] > self.kappa * self.J[k]:
                    state["exonerated"] |= 1 << j
            if state["exonerated"] >> j & 1:
                cleared |= bit
        return cleared

    def voltage_filter(self, s: dict, key: str, u: float) -> float:
        """U_filt of (2.3) at this tick's sampling instant: the 0.1 s filter (3.5) of the
        voltages of the ticks before. The tick's U_em_control, sent with the sensors
        sampled at the same instant, is applied from that instant on, so it enters the
        state after; using it at once put U_filt one tick early (a residual error of
        tau_U^-1 dt (U_em - U_filt) times the torque at every step of U_em)."""
        y = u if s[key] is None else s[key]
        s[key] = y + self.aU * (u - y)
        return y

    def sampled_gear(self, s: dict, x: dict[str, float]) -> int:
        """The gear the tick's sensors were sampled in: the gear command of the tick
        before. Like U_em_control, the tick's gear is applied from its sampling instant on,
        so at a shift the bus carries the new gear with speeds of the old one (pairing
        them put u_gb(new) w_gb(old) into w_em: 200 N m in System 1's T2 at a shift from
        neutral into first). Kept in s["gear"], range 0..n_gears."""
        cmd = min(max(int(round(x["gear"])), 0), self.n_gears)
        s["gear"] = cmd if s["gear_cmd"] is None else s["gear_cmd"]
        s["gear_cmd"] = cmd
        return s["gear"]

    def speed_filters(self, s: dict, w: float, key_in: str = "w_in", key_lp: str = "w_lp") -> None:
        """A speed through the input filter and the low-pass of (4.7), in s[key_in] and
        s[key_lp]; both always run, as w_gb = w_gb,sens holds even while the model is
        not valid (spec 4.5.2). System 3 also filters its EM-side speed estimates."""
        if s[key_lp] is None:
            s[key_lp] = s[key_in] = w
        s[key_in] += self.a_in * (w - s[key_in])
        s[key_lp] += self.a_lp * (w - s[key_lp])

    def road_bound(self, s: dict, start: bool, m: float) -> float:
        """A dynamic test's bound of what the road and the truck off the model put into
        its residual [N m], on a tick its model is valid: the force of Driveline.road_bound,
        which the positive, unit-gain filter of (4.3)-(4.6) cannot make larger, and the mass
        off by d_m in a w': linear, so (m' - m) filt(c w') exactly, with filt(c w') from the
        filter's own state in s["x_mass"] (w_gb's, also for T6 and T7 of System 3)."""
        if start:
            s["x_mass"] = self.rf.init(self.dl.c_mass, s["w_lp"], 0.0)
        a_w = self.rf.step(s["x_mass"], self.dl.c_mass, 0.0, s["w_in"])
        return self.dl.road_bound(m, self.d_m, self.d_Cr, self.grade) + self.d_m * m * abs(a_w)

    def filtered_bound(self, s: dict, key: str, start: bool, bound: float) -> float:
        """A bound of a dynamic test's b [N m] through the filter its residual goes
        through, (4.3)-(4.6) with a = 0, started like the residual's (4.7): the filter's
        impulse response is positive, so |filt(e)| <= filt(|e|) <= filt(bound)."""
        if start:
            s[key] = self.rf.init(0.0, 0.0, bound)
        return self.rf.step(s[key], 0.0, bound, 0.0)

    def dynamic_usable(self, usable: frozenset[str]) -> bool:
        """All messages the dynamic tests read are fresh (else they re-initialise)."""
        return self.dynamic_needs <= usable

    def step(self, state: dict, x: dict[str, float], usable: frozenset[str]) -> Outputs:
        r_all, valid_all = self.residuals(state, x, usable)
        bound_all = self.bounds(state, x) if self.robust else None
        r = [r_all[i] for i in self._pick]
        valid = [valid_all[i] for i in self._pick]
        gear = state["gear"]                     # the one the residuals used
        T, alarmed, tests = state["T"], state["failed"] if self.latch else 0, []
        for k in range(self.n_tests):
            ok = valid[k] and self.needs[k] <= usable
            rk = r[k]
            bk = bound_all[self._pick[k]] if bound_all else 0.0
            if ok:
                if state["valid"][k]:
                    # the same low-pass for the bound: |LP(e)| <= LP(|e|) <= LP(bound)
                    rk = state["r"][k] + self.r_gain[k] * (rk - state["r"][k])
                    bk = state["bound"][k] + self.r_gain[k] * (bk - state["bound"][k])
                T[k] = cusum_step(T[k], rk, self.nu[k][gear] + bk)   # adaptive threshold
            if T[k] > self.J[k]:
                alarmed |= 1 << k
            state["r"][k], state["bound"][k], state["valid"][k] = rk, bk, ok
            tests.append({"valid": ok, "alarm": bool(alarmed >> k & 1), "T_over_J": T[k] / self.J[k],
                          "r": rk, "T": T[k], "bound": bk})
        if self.latch:
            state["failed"] = alarmed
        c = candidates(alarmed, self.masks, self.all_faults)
        if self.exoneration:
            kept = c & ~self.exonerate(state, x, alarmed, gear)
            c = kept if kept else c          # never clear every candidate of an alarm
        return Outputs(tests, c, alarmed, gear)
