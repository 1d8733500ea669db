"""Each fault changes what it must and nothing else (spec 4.2)."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run
from plant_sim.faults import PARAMETER_FAULTS
from plant_sim.params import load_parameter_file, values
from plant_sim.sensors import load_sensor_specs

FAULT_T = 30.0     # the EM is driving then (about 136 Nm)
BASE = {"cycle": "ftp75", "duration_s": 40.0, "seed": 7}
SPECS = load_sensor_specs()[1]
P = values(load_parameter_file())


@pytest.fixture(scope="module")
def healthy():
    return run(BASE)


def _with(fault: str, magnitude: float):
    return run({**BASE, "faults": [{"name": fault, "start_s": FAULT_T, "magnitude": magnitude}]})


def _first_faulty_tick(r) -> int:
    return int(np.searchsorted(r["time_s"], FAULT_T - 1e-9))


def test_runs_are_identical_before_the_fault(healthy):
    r = _with("f_batt_sc", 0.5)
    k = _first_faulty_tick(r)
    assert np.array_equal(r.data[:k], healthy.data[:k])


def test_battery_short_circuit_halves_the_pack_voltage(healthy):
    r = _with("f_batt_sc", 0.5)
    k = _first_faulty_tick(r)
    R_i, n = P["buffer"]["R_i"], P["buffer"]["n_cells"]
    ocv = r["U_batt"][k:] + 0.5 * n * R_i * r["I_batt"][k:]       # U_batt = n U_oc - n R_i I
    ocv_healthy = healthy["U_batt"][k:] + n * R_i * healthy["I_batt"][k:]
    assert np.all(np.abs(ocv / ocv_healthy - 0.5) < 0.005)
    assert np.all(np.abs(r["U_batt"][k:] / healthy["U_batt"][k:] - 0.5) < 0.1)


def test_em_torque_constant_fault_scales_torque_not_current(healthy):
    r = _with("f_em_ki", 0.5)
    k = _first_faulty_tick(r)
    assert r["T_em"][k] == pytest.approx(0.5 * healthy["T_em"][k])
    assert r["I_em"][k] == pytest.approx(healthy["I_em"][k])


def test_em_resistance_fault_doubles_torque_and_current_at_once(healthy):
    r = _with("f_em_R", 0.5)
    k = _first_faulty_tick(r)
    assert abs(healthy["T_em"][k]) > 1.0
    assert r["T_em"][k] == pytest.approx(2.0 * healthy["T_em"][k])
    assert r["I_em"][k] == pytest.approx(2.0 * healthy["I_em"][k])


def test_power_electronics_fault_scales_the_applied_voltage_not_the_command(healthy):
    r = _with("f_pe", 0.5)
    k = _first_faulty_tick(r)
    assert r["U_em_control"][k] == healthy["U_em_control"][k]
    assert r["U_em"][k] == pytest.approx(0.5 * r["U_em_control"][k])


@pytest.mark.parametrize("sensor", list(SPECS))
def test_sensor_offset_moves_only_that_sensors_measured_value(sensor, healthy):
    offset = 10.0
    r = _with(SPECS[sensor].fault, offset)
    k = _first_faulty_tick(r)
    col = r.names.index(f"{sensor}_sens")
    # at the first faulty tick the plant is the same and only this sensor reads off
    assert r[f"{sensor}_sens"][k] - healthy[f"{sensor}_sens"][k] == pytest.approx(offset)
    # (U_em is measured after the EM controller has read w_em_sens and U_batt_a_sens)
    skip = {col, r.names.index("U_em_sens")} if sensor in ("w_em", "U_batt_a") else {col}
    same = [i for i, n in enumerate(r.names) if n.endswith("_sens") and i not in skip]
    assert np.array_equal(r.data[k, same], healthy.data[k, same])
    for name in ("v", "w_ice", "w_gb", "U_batt", "I_batt", "SoC", "T_em"):
        assert r[name][k] == healthy[name][k]
    # a sensor no controller reads changes nothing else over the whole run
    if sensor in ("w_gb", "w_w", "I_em", "U_em", "T_em", "U_batt_b"):
        others = [i for i in range(len(r.names)) if i != col]
        assert np.array_equal(r.data[:, others], healthy.data[:, others])
        assert np.allclose(r[f"{sensor}_sens"][k:] - healthy[f"{sensor}_sens"][k:], offset)


def _strong(name: str) -> list[float]:
    """Magnitudes that push a fault hard both ways: a parameter fault to a fifth or five
    times (a fifth of the cells), a sensor offset of 50 units either way."""
    if name == "f_batt_sc":
        return [0.2, 0.9]
    if name in PARAMETER_FAULTS:
        return [0.2, 5.0]
    return [-50.0, 50.0]


ALL_FAULTS = sorted({*PARAMETER_FAULTS,
                     *(s.fault for s in SPECS.values() if s.fault)})


@pytest.mark.slow
@pytest.mark.parametrize("fault", ALL_FAULTS)
def test_soc_stays_in_the_bms_window_under_every_fault(fault):
    """The BMS's contactor keeps SoC in [SoC_min, SoC_max] (within one sub-step's charge)
    over a whole FTP75 with the fault from 100 s. Before: 2.998 with a fifth of the cells
    left, 1.519 at f_pe 0.5, -1.839 at f_pe 1.5, -0.149 with I_batt_sens 50 A low."""
    lo, hi = P["buffer"]["SoC_min"], P["buffer"]["SoC_max"]
    for magnitude in _strong(fault):
        r = run({"cycle": "ftp75", "seed": 3,
                 "faults": [{"name": fault, "start_s": 100.0, "magnitude": magnitude}]})
        soc = r["SoC"]
        assert lo - 1e-4 <= soc.min() and soc.max() <= hi + 1e-4, (magnitude, soc.min(), soc.max())
        assert 0.0 <= soc.min() and soc.max() <= 1.0
        if soc.max() >= hi or soc.min() <= lo:         # tripped: no current to the end
            last = np.flatnonzero(r["I_batt"] != 0.0)[-1]
            assert last < len(soc) - 80 and np.all(r["T_em"][last + 1:] == 0.0)
