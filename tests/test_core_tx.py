"""ECU Com's transmit side in C (src/com_tx.c through CSystem.packers and CCom.packers)
against the Python Ecu's frames over truckbus.packer: the status, candidates and health
frames of the same outputs and counters are the same bytes, in both builds, for values in
and far beyond the DBC's ranges, tests beyond a system's own, tick numbers past 2^20 and
counts past 2^16; a T/J that is not a number is refused by both."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings, strategies as st

from ecu_diag.calibration import load_calibration
from ecu_diag.core.binding import Core
from ecu_diag import diagnoser
from ecu_diag.ecu import Ecu
from truckbus.codec import REFUSALS
from truckbus.dbc import load_database

DB = load_database()
CAL = load_calibration()
STATUS = [f"ECU_TEST_STATUS_{n}" for n in range(1, 5)]


def f32(x: float) -> float:
    return struct.unpack("f", struct.pack("f", x))[0]


T_OVER_J = st.one_of(st.floats(0.0, 65.535), st.floats(-1e3, 1e9), st.sampled_from(
    [0.0, 0.0005, 0.0015, 65.535, 65.5345, 65.5355, -0.0, 1e300, float("inf"), -float("inf")]))
RESULT = st.tuples(st.booleans(), st.booleans(), T_OVER_J)


def _pair(core: Core, system: int, results, candidates: int, alarmed: int, tick: int):
    """A Python Ecu and the C system's packers holding the same outputs of a tick."""
    c_system = getattr(core, f"system{system}")()
    out = c_system._c_out
    out.n_tests = c_system.n_tests
    tests = []
    for k in range(c_system.n_tests):
        valid, alarm, t_over_j = results[k]
        value = f32(t_over_j) if core.numeric == "float" else t_over_j
        out.tests[k].valid, out.tests[k].alarm, out.tests[k].T_over_J = valid, alarm, value
        tests.append(diagnoser.TestResult(valid=valid, alarm=alarm, T_over_J=value))
    out.candidates, out.alarmed = candidates, alarmed
    ecu = Ecu(DB, CAL, system)
    ecu.outputs = diagnoser.Outputs(tests, candidates, alarmed)
    ecu.last_tick = tick
    return ecu, c_system.packers()


@pytest.mark.slow
@pytest.mark.parametrize("numeric", ["double", "float"])
@settings(max_examples=150, deadline=None)
@given(system=st.sampled_from([1, 2, 3]), results=st.lists(RESULT, min_size=8, max_size=8),
       candidates=st.integers(0, (1 << 16) - 1), alarmed=st.integers(0, 255),
       tick=st.integers(0, 1 << 40), counter=st.integers(0, 15))
def test_status_and_candidates_frames_are_the_pythons(cores, numeric, system, results,
                                                     candidates, alarmed, tick, counter):
    ecu, packers = _pair(cores[numeric], system, results, candidates, alarmed, tick)
    for name in STATUS + ["ECU_CANDIDATES"]:
        assert packers[name](counter, tick) == ecu._packers[name](counter, tick), name


@pytest.mark.parametrize("numeric", ["double", "float"])
@settings(max_examples=100, deadline=None)
@given(counts=st.lists(st.integers(0, (1 << 32) - 1), min_size=6, max_size=6),
       counter=st.integers(0, 15))
def test_health_frames_are_the_pythons(cores, numeric, counts, counter):
    c_com = cores[numeric].com(CAL["com"]["timeout_ticks"])
    ecu = Ecu(DB, CAL, 1)
    for i, kind in enumerate(REFUSALS):
        c_com.state.refused[i] = counts[i]
        ecu.com.refused[kind] = counts[i]
    c_com.state.timeouts = ecu.com.timeouts = counts[5]
    packers = c_com.packers()
    for name in ("ECU_HEALTH_1", "ECU_HEALTH_2"):
        assert packers[name](counter, 0) == ecu._packers[name](counter, 0), name


@pytest.mark.parametrize("numeric", ["double", "float"])
def test_a_t_over_j_that_is_not_a_number_is_refused_by_both(cores, numeric):
    results = [(True, False, 1.0)] * 8
    results[1] = (True, True, math.nan)
    ecu, packers = _pair(cores[numeric], 3, results, 0, 0, 5)
    for pack in (packers["ECU_TEST_STATUS_1"], ecu._packers["ECU_TEST_STATUS_1"]):
        with pytest.raises(ValueError):
            pack(0, 5)
    assert packers["ECU_TEST_STATUS_2"](0, 5) == ecu._packers["ECU_TEST_STATUS_2"](0, 5)
