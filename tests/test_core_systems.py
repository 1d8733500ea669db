"""Diagnosis Systems 2 and 3 in C (src/system2.c and src/system3.c over src/diagnosis.c,
through binding.CSystem2 and CSystem3) against ecu_diag.systems' System2 and System3, tick
for tick, on the decoded ticks of short plant runs with each system's noise
(bench.scenarios.SYSTEM_NOISE): fault-free FTP75 for 120 s, and each of the system's
faults from 40 s in 100 s runs, and the f_batt_sc run's frames through the Python Com
with PLANT_BATTERY and then PLANT_DRIVER missing past the timeout while the dynamic tests
are valid; with the shipped calibration (robust, with exoneration) and with it made
nominal (``robust = false``, a library built from its own generated files). And with the
road on board ([systemN.road] enabled, robust and not, each with its library by
library.core_for): 300 s runs over graded roads with every road sensor biased,
fault-free, with a road sensor's fault and two of the system's faults from 180 s, and the
fault-free run's frames with PLANT_ROAD and then PLANT_DRIVER missing past the timeout:
the road learned at the Python's tick with its values, the tests on it, the road's own
tests and the road faults' exonerations.

The double build gives the Python's every residual, bound, T and T/J within 1e-9 relative
(1e-9 absolute near zero; measured: equal, bit for bit), the same valid flags, alarms,
candidates and gears, and the same state after every tick (the filters, the residual
filters' states, System 3's T4 four, its speed filters and SoC low-pass, the engaged
counter, the fuel used). The float build gives the same candidates at the end of every
run and alarm onsets within ``onset_ticks`` of the Python's, with T/J within
``float_tj`` (measured, in the comments)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from corelib import (DT, ROAD_BIAS, SIGNAL_BIT, TIMEOUT, Runs, double_run, float_runs,
                     float_summary, libraries as build_libraries, reports_once,
                     road_libraries as build_road_libraries, same_event_memory, same_tests,
                     timeouts_invalidate)
from ecu_diag.core.binding import Core
from ecu_diag.isolation import candidates
from ecu_diag.systems import create

pytestmark = pytest.mark.slow      # drives whole cycles (make check leaves it out)

# the timeout runs: (message, first tick, ticks) of frames not sent; on the road,
# PLANT_ROAD (from 106.25 s) and then PLANT_DRIVER (from 250 s) missing while T3 runs on it
DROPS = [("PLANT_BATTERY", 4000, TIMEOUT + 5), ("PLANT_DRIVER", 6100, TIMEOUT + 9)]
ROAD_DROPS = [("PLANT_ROAD", 8500, TIMEOUT + 5), ("PLANT_DRIVER", 20000, TIMEOUT + 9)]
ROAD_FAULTS = {"f_a_x_sens": 0.5, "f_grade_sens": 0.03, "f_m_sens": 5000.0, "f_em_ki": 0.5}
# a_level and e_level, means over the same 2000 ticks, within 1e-3 with the road
FLOAT_ROAD = {"b_a": 1e-4, "kappa": 3e-3, "g_level": 1e-4, "m_level": 3e-5, "a_level": 1e-3,
              "e_level": 1e-3}
ONSET_TICKS = 1                         # alarm onsets (see the float test's print)
ROAD_ONSET_TICKS = 3                    # with the road on board: measured 2 (T3 on f_em_ki)
LEARNED_AT, ON_AT = 5957, 5958          # the Python's road learned, its tests first on it [tick]


@dataclass
class Case:
    """One system's runs and what they end with."""
    system: int
    faults: dict[str, float]
    # the candidates each run ends with (the Python's, measured), by (calibration, run);
    # a run not named ends with its fault alone, the timeout run with f_batt_sc's
    ends: dict
    # the float build's |d(T/J)| while T/J <= 1 (absolute) and beyond (relative), allowed
    float_tj: dict
    memory_fault: str                   # the run whose DTC the ECU's event memory checks
    road_fault: str                     # the road runs' second fault of the system
    road_ends: dict                     # as ends, on the road; the timeout: fault-free's
    float_tj_road: tuple[float, float]
    road_tests: list[str]               # the tests with the road on
    road_exonerated: list[str]          # the faults their exonerations clear
    runs: Runs = field(init=False)
    road_runs: Runs = field(init=False)

    def __post_init__(self):
        self.runs = Runs(self.system, self.faults, DROPS)
        self.road_runs = Runs(self.system, {**ROAD_FAULTS, self.road_fault: self.faults[self.road_fault]},
                              ROAD_DROPS, road=True)


_T2 = ("f_em_R", "f_pe", "f_batt_sc", "f_U_batt_sens_b", "f_w_gb_sens")
CASES = {
    2: Case(
        2, {"f_em_ki": 0.5, "f_em_R": 0.5, "f_pe": 0.5, "f_batt_sc": 0.5, "f_U_em_sens": 20.0},
        # the fault alone, but where the robust tests, which absorb model.bounds, are not
        # sensitive enough in 60 s of fault: f_em_ki at 0.5 alarms none of them, f_pe and
        # f_batt_sc at 0.5 only T1 and T2 (nominal: isolated at 47.7, 42.2 and 47.0 s)
        {("robust", "f_em_ki"): (), ("robust", "f_pe"): ("f_pe", "f_U_em_sens"),
         ("robust", "f_batt_sc"): ("f_em_R", "f_batt_sc")},
        # measured over the 7 runs: 3.0e-6 and 3.1e-5 (robust), 7.2e-3 and 6.6e-3 (nominal:
        # T3's and T4's residuals are differences of terms of thousands of N m, their nu a
        # few N m)
        {"robust": (1e-5, 1e-4), "nominal": (1.5e-2, 1.5e-2)},
        "f_em_R",
        "f_pe",
        # none without a fault, the fault itself for the road sensors' faults and the rest;
        # f_em_ki not isolated here, as docs/road.md measures at scale
        {("road", "fault_free"): (), ("road", "f_em_ki"): ()},
        # the road learned at the Python's tick in every run, its learned values within
        # FLOAT_ROAD relative: measured b_a 2.3e-5, kappa 1.6e-4 (the EM torque's regressor,
        # the less determined), g_level 1.7e-5, m_level 6.3e-6 (0.26 kg: the float sum of
        # 2000 masses of 41 t); |d(T/J)| measured 9.5e-3 and 9.3e-3 (T4 on the map's grade)
        (2e-2, 2e-2),
        ["T1", "T2", "T3", "T4", "T5", "T6", "T7"],
        ["f_U_em_sens", "f_em_R", "f_pe", "f_a_x_sens", "f_grade_sens", "f_m_sens"]),
    3: Case(
        3, {"f_em_ki": 0.5, "f_em_R": 0.5, "f_pe": 0.5, "f_batt_sc": 0.5, "f_U_batt_sens_a": 20.0,
            "f_U_batt_sens_b": 20.0, "f_w_gb_sens": 10.0},
        # the robust tests, which absorb model.bounds, mostly do not isolate these faults in
        # 60 s (T2 alone alarms for f_em_R, f_pe and f_w_gb_sens)
        {("robust", "f_em_ki"): (), ("nominal", "f_em_ki"): ("f_em_ki", "f_pe"),
         ("robust", "f_em_R"): _T2, ("robust", "f_pe"): _T2,
         ("robust", "f_batt_sc"): ("f_pe", "f_batt_sc", "f_U_batt_sens_b"),
         ("robust", "f_w_gb_sens"): _T2, ("nominal", "f_w_gb_sens"): ("f_pe", "f_w_gb_sens"),
         ("robust", "timeout"): ("f_em_R", "f_pe", "f_batt_sc", "f_U_batt_sens_b")},
        # measured 3.9e-3 and 3.6e-3 (robust; T5), 6.2e-3 and 5.7e-3 (nominal; T3): the
        # dynamic tests' residuals are differences of terms of thousands of N m, their nu a
        # few N m
        {"robust": (1e-2, 1e-2), "nominal": (1.5e-2, 1.5e-2)},
        "f_U_batt_sens_b",
        "f_w_gb_sens",
        # f_em_ki and f_w_gb_sens not isolated here, as docs/road.md measures at scale
        {("road", "fault_free"): (), ("road", "f_em_ki"): (), ("road", "f_w_gb_sens"): ()},
        # measured b_a 4.8e-6, kappa 2.6e-5, g_level 1.7e-5, m_level 6.3e-6; |d(T/J)|
        # 2.9e-3 and 5.4e-3
        (5e-3, 1e-2),
        ["T1", "T2", "T3", "T4", "T5", "T6", "T8", "T9"],
        ["f_U_batt_sens_b", "f_pe", "f_w_gb_sens", "f_a_x_sens", "f_grade_sens", "f_m_sens"]),
}
SYSTEMS = pytest.mark.parametrize("system", sorted(CASES))
RUN_CASES = [(n, run) for n, c in CASES.items() for run in c.runs.names]
ROAD_CASES = [(n, run) for n, c in CASES.items() for run in c.road_runs.names]


def _ends(py, ends: dict, calibration: str, run: str, timeout_of: str) -> int:
    """The candidate mask a run ends with: ends', else its fault's, else the fault alone."""
    fault = timeout_of if run == "timeout" else run
    names = ends.get((calibration, run), ends.get((calibration, fault), (fault,)))
    return sum(1 << py.faults.index(f) for f in names)


@pytest.fixture(scope="module")
def libraries(tmp_path_factory):
    """system -> {calibration: (calibration, library directory)}, built when first asked."""
    built: dict[int, dict[str, tuple[dict, Path]]] = {}

    def get(system: int) -> dict[str, tuple[dict, Path]]:
        if system not in built:
            built[system] = build_libraries(system, tmp_path_factory.mktemp(f"nominal{system}"))
        return built[system]
    return get


@SYSTEMS
def test_the_generated_tests_read_what_the_python_tests_read(libraries, system):
    same_tests(system, libraries(system))


@pytest.mark.parametrize("calibration", ["robust", "nominal"])
@pytest.mark.parametrize("system,run", RUN_CASES)
def test_the_double_build_gives_the_pythons_outputs_and_state(libraries, system, run, calibration):
    case = CASES[system]
    cal, directory = libraries(system)[calibration]
    py = create(system, cal, SIGNAL_BIT, DT)
    steps, worst = double_run(system, cal, Core("double", directory, cal), case.runs.ticks(run),
                              f"{run} {calibration}")
    outputs = [p for p, _ in steps]
    cleared = sum(p.candidates != candidates(p.alarmed, py.masks, py.all_faults) for p in outputs)
    shadowed = sum(any(d.shadow) for _, d in steps)
    print(f"\n{run} {calibration} double: largest difference {worst:.3g} relative, "
          f"{shadowed} ticks with a shadow CUSUM above 0, {cleared} with a candidate cleared")
    expected = 0 if run == "fault_free" else _ends(py, case.ends, calibration, run, "f_batt_sc")
    assert outputs[-1].candidates == expected
    # the dynamic tests ran: valid on some ticks of every run
    assert all(any(o.tests[k].valid for o in outputs)
               for k, name in enumerate(py.test_names) if name in py.dynamic)
    if run == "timeout":
        timeouts_invalidate(system, cal, case.runs, outputs)
        # the messages time out while the dynamic model is valid (T3 valid the tick before)
        k3 = py.test_names.index("T3")
        assert all(outputs[first - 1].tests[k3].valid for _, first, _ in case.runs.drops)


@pytest.mark.parametrize("calibration", ["robust", "nominal"])
@SYSTEMS
def test_the_float_build_gives_the_same_decisions(libraries, system, calibration):
    case = CASES[system]
    cal, directory = libraries(system)[calibration]
    m = float_runs(system, cal, Core("float", directory, cal), case.runs, ONSET_TICKS)
    print(float_summary(calibration, m))
    tj = case.float_tj[calibration]
    assert m["tj_small"] <= tj[0] and m["tj_beyond"] <= tj[1]


@SYSTEMS
def test_the_report_call_hands_on_each_ticks_outputs_once(libraries, system):
    case = CASES[system]
    reports_once(system, libraries(system)["robust"][1], case.runs.ticks(case.memory_fault)[:600])


@SYSTEMS
def test_an_ecu_with_the_c_system_keeps_the_pythons_event_memory(libraries, system):
    """CSystemN in place of SystemN (ecu.Ecu's diagnoser): the same frames out, the same
    DTCs, confirmed at the same ticks."""
    case = CASES[system]
    cal, directory = libraries(system)["robust"]
    python = same_event_memory(system, cal, directory, case.runs.ticks(case.memory_fault))
    assert python and {d["name"] for d in python} == {case.memory_fault}, python


# -- the road on board ------------------------------------------------------------------

@pytest.fixture(scope="module")
def road_libraries():
    built: dict[int, dict[str, tuple[dict, Path]]] = {}

    def get(system: int) -> dict[str, tuple[dict, Path]]:
        if system not in built:
            built[system] = build_road_libraries(system)
        return built[system]
    return get


@SYSTEMS
def test_the_generated_road_tests_read_what_the_python_tests_read(road_libraries, system):
    """With the road on: the road's tests in, the road faults in the fault list and masks,
    the road signals among the dynamic tests' needs, nu_road and J_road."""
    case = CASES[system]
    same_tests(system, road_libraries(system))
    py = create(system, road_libraries(system)["road"][0], SIGNAL_BIT, DT)
    assert py.test_names == case.road_tests and py.road
    assert py.faults[-3:] == ["f_a_x_sens", "f_grade_sens", "f_m_sens"]
    assert [e[2] for e in py.exoneration] == case.road_exonerated


@pytest.mark.parametrize("system,run", ROAD_CASES)
def test_the_double_build_learns_the_road_and_runs_on_it_as_the_python(road_libraries, system,
                                                                        run):
    """Every tick's outputs and state equal, the road's learning included (double_run):
    the road learned before the faults, at the Python's tick, near the sensors' biases."""
    case, calibration = CASES[system], "road"
    cal, directory = road_libraries(system)[calibration]
    py = create(system, cal, SIGNAL_BIT, DT)
    road: dict = {}
    steps, worst = double_run(system, cal, Core("double", directory, cal),
                              case.road_runs.ticks(run), f"{run} {calibration}", road)
    outputs = [p for p, _ in steps]
    cleared = sum(p.candidates != candidates(p.alarmed, py.masks, py.all_faults) for p in outputs)
    learned = road["final"]
    print(f"\n{run} {calibration} double: largest difference {worst:.3g} relative, road learned "
          f"at tick {road['learned_at']}, on at {road['on_at']}: b_a {learned.b_a:.5g} m/s^2, "
          f"kappa {learned.kappa:.5g}, g_level {learned.g_level:.5g} "
          f"m/s^2, m_level {learned.m_level:.6g} kg; {cleared} ticks with a candidate cleared")
    assert (road["learned_at"], road["on_at"]) == (LEARNED_AT, ON_AT)
    g = cal["model"]["driveline"]["g"]
    assert abs(learned.b_a - ROAD_BIAS["a_x"]) < 0.015
    assert abs(learned.g_level - (g * ROAD_BIAS["grade"] - ROAD_BIAS["a_x"])) < 0.01
    assert abs(learned.m_level - 40_000.0 * (1.0 + ROAD_BIAS["m"])) < 100.0
    assert outputs[-1].candidates == _ends(py, case.road_ends, calibration, run, "fault_free")
    # every test ran: the dynamic ones on the road, the road's own once it was learned
    assert all(any(o.tests[k].valid for o in outputs) for k in range(py.n_tests))
    if run == "timeout":
        timeouts_invalidate(system, cal, case.road_runs, outputs)
        k3 = py.test_names.index("T3")
        assert all(outputs[first - 1].tests[k3].valid for _, first, _ in case.road_runs.drops)


@SYSTEMS
def test_the_float_build_learns_the_road_and_decides_as_the_python(road_libraries, system):
    case, calibration = CASES[system], "road"
    cal, directory = road_libraries(system)[calibration]
    m = float_runs(system, cal, Core("float", directory, cal), case.road_runs, ROAD_ONSET_TICKS,
                   case.road_runs.names)
    print(float_summary(calibration, m))
    assert all(py == c for py, c in m["learned"].values()), m["learned"]
    assert all(m["road_values"][k] <= v for k, v in FLOAT_ROAD.items()), m["road_values"]
    assert m["tj_small"] <= case.float_tj_road[0] and m["tj_beyond"] <= case.float_tj_road[1]


@SYSTEMS
def test_an_ecu_with_the_c_system_and_the_road_keeps_the_pythons_event_memory(road_libraries,
                                                                              system):
    """The road on board through ecu.Ecu: f_a_x_sens's DTC confirmed at the Python's tick."""
    cal, directory = road_libraries(system)["road"]
    python = same_event_memory(system, cal, directory, CASES[system].road_runs.ticks("f_a_x_sens"))
    assert python and {d["name"] for d in python} == {"f_a_x_sens"}, python
