"""The choices beyond the spec in the diagnosis systems, each against what it claims:
the input filter of (4.3)-(4.6), re-initialisation with r = 0, nu scheduled on the gear,
latched alarms, and the calibration rule that writes the gear tables."""

from __future__ import annotations

import copy

import numpy as np

from ecu_diag.calibration import load_calibration
from ecu_diag.driveline import ResidualFilter
from ecu_diag.equations import residual_filter_init, residual_filter_step
from ecu_diag.systems.system1 import System1
from bench.calibrate import MIN_TICKS, N_GEARS, derive

DT = 0.0125
CAL = load_calibration()


def _run_filter(tau, w, b, a=1500.0, alpha=0.1):
    rf = ResidualFilter(alpha, DT, tau)
    g = rf.g
    w_in = w[0]
    x, b_f = residual_filter_init(rf, a, w_in, b[0])
    out = []
    for wk, bk in zip(w, b):
        w_in += g * (wk - w_in)
        r, x, b_f = residual_filter_step(rf, x, b_f, a, bk, w_in)
        out.append(r)
    return np.array(out)


def test_a_consistent_acceleration_gives_no_residual_with_or_without_the_input_filter():
    a, n = 1500.0, 4000
    t = np.arange(n) * DT
    w = 50.0 + 2.0 * t                         # w' = 2 rad/s^2, so b = -a w' balances (4.2)
    b = np.full(n, -a * 2.0)
    for tau in (0.0, 0.5):
        r = _run_filter(tau, w, b, a)
        # the start has faded; left are the holds of w over a tick, each alpha a w' dt / 2
        # = 1.9 N m (one in (4.5), one in the input filter)
        assert np.abs(r[-800:]).max() < 2.5 * (2 if tau else 1)


def test_the_input_filter_cuts_the_speed_sensor_noise_in_the_residual():
    rng = np.random.default_rng(0)
    n = 40000
    w = 100.0 + 2.0 * rng.standard_normal(n)   # sigma 2 rad/s: power 0.05 at 80 Hz (docs/readings.md)
    b = np.zeros(n)
    spec = _run_filter(0.0, w, b)[800:].std()
    filtered = _run_filter(0.5, w, b)[800:].std()
    assert spec > 250.0                         # alpha a sigma = 300 N m of white noise
    assert filtered < spec / 5


def test_an_offset_in_b_comes_through_whole_after_both_poles():
    n = 8000
    r = _run_filter(0.5, np.full(n, 80.0), np.r_[np.zeros(800), np.full(n - 800, 100.0)])
    assert abs(r[-1] - 100.0) < 1.0            # static gain 1: a fault in b is seen in full


def _system1(latch: bool, nu_by_gear=None):
    cal = copy.deepcopy(CAL)
    cal["system1"]["latch_alarms"] = latch
    cal["system1"]["robust"] = False          # the spec's tests: nu and J alone
    for t in cal["system1"]["tests"].values():
        t["nu"], t["J"] = 1.0, 10.0
    if nu_by_gear is not None:
        cal["system1"]["tests"]["T1"]["nu"] = nu_by_gear
    msgs = {s: 1 for s in ("U_em_control", "U_em", "T_em", "w_gb", "gear", "I_em", "I_batt",
                              "SoC_est")}
    return System1(cal, msgs, DT)


def _inputs(r1: float, gear: int = 3) -> dict:
    return {"U_em_control": 100.0 + r1, "U_em": 100.0, "T_em": 0.0, "w_gb": 0.0, "gear": gear,
            "I_em": 0.0, "I_batt": 0.0, "SoC_est": 0.5}


def test_a_latched_alarm_stays_when_the_test_quantity_falls_back():
    for latch in (True, False):
        d = _system1(latch)
        st = d.init_state()
        for _ in range(20):
            out = d.step(st, _inputs(5.0), 1)   # s = 4 a tick: T passes J = 10
        assert out.tests[0].alarm
        for _ in range(200):
            out = d.step(st, _inputs(0.0), 1)   # T decays to 0
        assert out.tests[0].T == 0.0
        assert out.tests[0].alarm is latch


def test_nu_follows_the_selected_gear():
    table = [100.0] * (N_GEARS + 1)
    table[5] = 1.0
    d = _system1(False, table)
    for gear, alarms in ((5, True), (4, False)):
        st = d.init_state()
        for _ in range(20):
            out = d.step(st, _inputs(5.0, gear), 1)
        assert out.gear == gear and out.tests[0].alarm is alarms


def test_calibration_gives_each_gear_its_own_percentile_and_sparse_gears_the_overall_one():
    rng = np.random.default_rng(1)
    n = 20 * MIN_TICKS
    gear = np.where(np.arange(n) < n // 2, 2, 9)
    gear[:MIN_TICKS // 2] = 11                  # too few ticks in 11 for its own percentile
    r = (rng.standard_normal(n) * np.where(gear == 2, 10.0, 1.0))[:, None]
    valid = np.ones((n, 1), bool)
    nu, J = derive([(r, valid, ["T1"], gear, r)])["T1"]
    assert 20.0 < nu[2] < 30.0 and 2.0 < nu[9] < 3.0           # 2.58 sigma
    overall = float(np.quantile(np.abs(r[:, 0]), 0.99))
    assert nu[11] == overall and nu[0] == overall
    assert J >= 2.0 * max(nu)


def test_a_low_passed_residual_starts_on_its_first_valid_value_then_follows_the_filter():
    d = _system1(False)
    d.r_gain[0] = g = 1.0 - np.exp(-DT / 0.1)       # as lowpass_tau_s = 0.1 in the calibration
    st = d.init_state()
    assert d.step(st, _inputs(5.0), 1).tests[0].r == 5.0
    r = d.step(st, _inputs(0.0), 1).tests[0].r
    assert abs(r - 5.0 * (1.0 - g)) < 1e-12


def test_the_extra_test_T7_of_system3_runs_only_when_enabled():
    from ecu_diag.systems.system3 import System3
    for enabled in (True, False):
        cal = copy.deepcopy(CAL)
        for t in cal["system3"]["tests"].values():
            t["nu"], t["J"] = 1.0, 10.0
        cal["system3"]["tests"]["T7"]["enabled"] = enabled
        d = System3(cal, {s: 1 for r in System3.reads.values() for s in r}, DT)
        names = ["T1", "T2", "T3", "T4", "T5", "T6"] + (["T7"] if enabled else [])
        assert d.test_names == names and d.t7 is enabled
        x = {s: 0.0 for r in System3.reads.values() for s in r} | {"SoC_est": 0.5, "gear": 6.0,
                                                                  "clutch": 1.0, "w_gb": 50.0}
        st = d.init_state()
        out = d.step(st, x, 1)
        assert len(out.tests) == len(names)


def test_U_filt_is_the_filter_of_the_voltages_of_the_ticks_before():
    # the plant samples T_em at the start of a tick, then applies that tick's U_em_control
    # for the tick: T_em(t_k) follows U_filt(t_k), which has not seen U_em_control[k] yet
    m = CAL["model"]
    d = _system1(False)
    st = d.init_state()
    g = 1.0 - np.exp(-DT / m["tau_U"])
    w_gb, gear = 40.0, 3
    w_em = m["u_em"] * m["ratios"][gear - 1] * w_gb
    U_filt, worst = 150.0, 0.0
    for k in range(200):
        U = 150.0 if k < 50 else 220.0                  # a step at tick 50
        T_em = (U_filt - w_em * m["k_a"]) * m["k_i"] / m["R_em"]
        x = _inputs(0.0, gear) | {"U_em_control": U, "U_em": U, "T_em": T_em, "w_gb": w_gb}
        worst = max(worst, abs(d.step(st, x, 1).tests[1].r))
        U_filt += g * (U - U_filt)
    assert worst < 1e-9        # one tick early, the step alone gave 0.12 x 70 V x k_i / R_em


def _system3(**inputs):
    from ecu_diag.systems.system3 import System3
    cal = copy.deepcopy(CAL)
    for t in cal["system3"]["tests"].values():
        t["nu"], t["J"] = 1e9, 1e12
    d = System3(cal, {s: 1 for r in System3.reads.values() for s in r}, DT)
    x = {s: 0.0 for r in System3.reads.values() for s in r} | {
        "SoC_est": 0.5, "gear": 6.0, "clutch": 1.0, "w_gb": 50.0} | inputs
    return d, x


def test_system3_T4_is_not_valid_where_the_roots_of_4_8_are_left_to_the_noise():
    from ecu_diag.truck_model import interp
    m = CAL["model"]
    n, R_i, R = m["n_cells"], m["R_i"], m["R_em"]
    U_oc = interp(0.5, m["soc_table"], m["U_oc_table"])
    w_em = m["u_em"] * m["ratios"][5] * 50.0
    h = w_em * m["k_a"] / (2.0 * R)

    def U_batt_for(P):          # P = (U_oc - U/n) U / (R_i R_em), solved for U near n U_oc
        return float(n * (U_oc + np.sqrt(U_oc * U_oc - 4.0 * P * R_i * R / n)) / 2.0)

    for P, posed in ((0.0, True), (-h * h, False), (-0.5 * h * h, True)):
        U = U_batt_for(P)
        d, x = _system3(U_batt_a=U, U_batt_b=U, U_em_control=150.0)
        st = d.init_state()
        for _ in range(round(14.0 / DT)):          # past the 3 s delay and the 10 s hold-off
            out = d.step(st, x, 1)
        assert out.tests[2].valid                 # T3: the model is valid
        assert out.tests[3].valid is posed        # T4: only where (4.8) is posed


def _system2(enabled=True):
    from ecu_diag.systems.system2 import System2
    cal = copy.deepcopy(CAL)
    for t in cal["system2"]["tests"].values():
        t["nu"], t["J"] = 1e9, 1e12
    cal["system2"]["tests"]["T5"]["enabled"] = enabled
    return System2(cal, {s: 1 for r in System2.reads.values() for s in r}, DT)


def test_system2_T5_sees_an_offset_on_U_em_sens_in_full_and_not_the_power_electronics():
    # the plant: U_em = k_pe U_em_control, U_filt its 0.1 s filter, I_em = (U_filt - k_a w_em)/R_em
    m = CAL["model"]
    g = 1.0 - np.exp(-DT / m["tau_U"])
    w_gb, gear = 40.0, 7
    w_em = m["u_em"] * m["ratios"][gear - 1] * w_gb
    for k_pe, offset in ((1.0, 0.0), (0.5, 0.0), (1.0, 20.0)):
        d = _system2()
        st = d.init_state()
        U_filt, r1, r5 = 150.0, [], []
        for k in range(400):
            U_control = 150.0 / k_pe if k < 50 else 260.0 / k_pe       # a voltage step at tick 50
            U = k_pe * U_control
            x = {s: 0.0 for r in d.reads.values() for s in r} | {
                "U_em_control": U_control, "U_em": U + offset, "I_em": (U_filt - w_em * m["k_a"]) / m["R_em"],
                "w_gb": w_gb, "gear": float(gear), "SoC_est": 0.5}
            out = d.step(st, x, 1)
            r1.append(out.tests[0].r)
            r5.append(out.tests[4].r)
            assert out.tests[4].valid                                  # valid in gear
            U_filt += g * (U - U_filt)
        assert np.allclose(r5, offset, atol=1e-9)       # the offset whole; k_pe not at all
        assert (abs(r1[-1]) > 100.0) is (k_pe != 1.0)   # T1 sees k_pe: U_em_control = 2 U_em


def test_the_extra_test_T5_of_system2_runs_only_when_enabled():
    for enabled in (True, False):
        d = _system2(enabled)
        assert d.test_names == ["T1", "T2", "T3", "T4"] + (["T5"] if enabled else [])
        x = {s: 0.0 for r in d.reads.values() for s in r} | {"SoC_est": 0.5, "gear": 7.0}
        out = d.step(d.init_state(), x, 1)
        assert len(out.tests) == len(d.test_names)
        assert out.tests[-1].valid is enabled       # T5 is valid in gear; T4 not yet
