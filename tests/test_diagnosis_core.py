"""CUSUM, isolation from the decision structures, and the DTC status bits."""

from __future__ import annotations

from hypothesis import given, strategies as st

from ecu_diag.calibration import load_calibration
from ecu_diag.equations import cusum_step
from ecu_diag.dem import CONFIRMED, PENDING, TEST_FAILED, Dem
from ecu_diag.isolation import candidates, fault_masks, names

CAL = load_calibration()


@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=200), st.floats(0, 100))
def test_cusum_recursion_equals_g_minus_its_running_minimum(rs, nu):
    T, g, g_min = 0.0, 0.0, 0.0
    for r in rs:
        T = cusum_step(T, r, nu)
        g += abs(r) - nu
        g_min = min(g_min, g)
        assert abs(T - (g - g_min)) < 1e-6 * (1 + abs(g))


def test_system1_isolates_every_fault_by_its_column_of_table_4_3():
    sc = CAL["system1"]
    faults, tests = sc["faults"], list(sc["tests"])
    masks = fault_masks(faults, {t: sc["tests"][t]["faults"] for t in tests}, tests)
    all_f = (1 << len(faults)) - 1
    assert candidates(0, masks, all_f) == 0                      # no alarm: no fault
    for i, f in enumerate(faults):
        alarmed = sum(1 << k for k, t in enumerate(tests) if f in sc["tests"][t]["faults"])
        assert names(candidates(alarmed, masks, all_f), faults) == [f]
    # one test alone leaves its whole fault set
    assert names(candidates(0b0010, masks, all_f), faults) == ["f_em_ki", "f_em_R", "f_pe"]


def test_dtc_goes_pending_then_confirmed_and_stays_in_history():
    dem = Dem({"x": {"uds": 0x1A0100, "spn": 1, "fmi": 2, "confirm_ticks": 80, "description": "d"}})
    assert dem.report("x", True, 100)
    d = dem.dtcs["x"]
    assert d.status & TEST_FAILED and d.status & PENDING and not d.status & CONFIRMED
    for t in range(101, 181):
        dem.report("x", True, t)
    assert d.status & CONFIRMED
    assert dem.report("x", False, 200)
    assert not d.status & TEST_FAILED and d.status & CONFIRMED
    assert [e for _, e in d.events] == ["set", "confirmed", "cleared"]
