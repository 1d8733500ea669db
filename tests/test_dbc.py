"""The DBC is the contract: it loads strictly, carries every signal the diagnosis
needs, with ranges and resolutions fit for fixed point, and fits the bus."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from plant_sim.road_sensors import load_road_specs
from plant_sim.sensors import load_sensor_specs
from truckbus.busload import bus_load, frame_bits
from truckbus.dbc import DEFAULT_DBC, ECU, PLANT, load_database, messages_from

DB = load_database()
RATE, SENSORS = load_sensor_specs()
ROAD = load_road_specs(RATE)             # the road sensors, an addition to the spec's
CONTROL = ["U_em_control", "gear", "clutch", "T_brake_control", "ice_controller", "T_ice_req",
           "T_em_req", "acc", "brake", "SoC_est"]


def plant_signals() -> dict:
    return {s.name: s for m in messages_from(DB, PLANT) for s in m.signals}


@pytest.mark.slow
def test_dbc_loads_strictly_and_dumps_cleanly():
    p = subprocess.run([sys.executable, "-m", "cantools", "dump", str(DEFAULT_DBC)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "PLANT_SPEED_A" in p.stdout and not p.stderr
    assert {n.name for n in DB.nodes} == {"PLANT", "ECU_DIAG", "TESTER"}


def test_every_sensor_and_control_signal_is_on_the_bus():
    names = plant_signals()
    assert set(SENSORS) | set(CONTROL) | set(ROAD) <= set(names)
    assert "tick" in names
    # the road sensors in a message of their own, every tick like the others
    road = DB.get_message_by_name("PLANT_ROAD")
    assert {s.name for s in road.signals} == set(ROAD) | {"crc", "alive_counter"}
    assert road.cycle_time == 12.5 and road.senders == [PLANT]


def test_ids_are_29_bit_j1939_and_every_message_has_a_cycle_time():
    for m in DB.messages:
        assert m.is_extended_frame and m.frame_id < (1 << 29) and m.protocol == "j1939"
        assert m.cycle_time
        # 8 bytes, but where fewer hold the signals (the road message): the fewest that do
        used = -(-max(s.start + s.length for s in m.signals) // 8)
        assert m.length == 8 or m.length == used, m.name
        assert m.length == used or m.name != "PLANT_ROAD"
    assert {m.frame_id & 0xFF for m in messages_from(DB, PLANT)} == {0x03}
    assert {m.frame_id & 0xFF for m in messages_from(DB, ECU)} == {0xF9}


def test_every_periodic_frame_has_alive_counter_and_crc():
    for m in DB.messages:
        names = {s.name for s in m.signals}
        assert {"alive_counter", "crc"} <= names, m.name
        crc = m.get_signal_by_name("crc")
        assert crc.length == 8 and crc.start % 8 == 0
        assert m.get_signal_by_name("alive_counter").length == 4


@pytest.mark.parametrize("name", list(SENSORS))
def test_sensor_resolution_is_at_most_a_quarter_of_its_noise_sigma(name):
    sigma = math.sqrt(SENSORS[name].additive_power * RATE)
    assert plant_signals()[name].scale <= sigma / 4


@pytest.mark.parametrize("name", list(ROAD))
def test_road_sensor_resolution_is_its_j1939_parameters(name):
    """ACCS's 0.01 m/s^2, VDS's 1/128 deg, VW's 0.5 kg: the resolution is part of the
    sensor's error model, the bus carries it as it is."""
    s = plant_signals()[name]
    assert s.scale == pytest.approx(ROAD[name].resolution, rel=1e-12) and s.offset == 0
    assert {"a_x": 0.01, "grade": math.radians(1 / 128), "m": 0.5}[name] == \
        pytest.approx(s.scale, rel=1e-12)


def test_road_ranges_cover_the_envelope():
    """+-8 % grades, 15-44 t, each sensor's bias and noise at their worst, and its range."""
    sigs = plant_signals()
    assert sigs["a_x"].maximum >= ROAD["a_x"].range and sigs["a_x"].minimum <= -ROAD["a_x"].range
    worst = math.atan(0.08) + ROAD["grade"].bias_max + 5 * ROAD["grade"].sigma
    assert sigs["grade"].maximum >= worst + ROAD["grade"].fault_max - 0.01
    assert sigs["grade"].minimum <= -worst
    heaviest = 44_000 * (1 + ROAD["m"].bias_max + 5 * ROAD["m"].sigma)
    assert sigs["m"].minimum <= 0 and sigs["m"].maximum >= heaviest + ROAD["m"].fault_max


def test_ranges_cover_the_physical_range_with_margin(ftp75_run):
    sigs = plant_signals()
    for name, s in sigs.items():
        if name in ("crc", "alive_counter", "tick"):
            continue
        col = f"{name}_sens" if name in SENSORS or name in ROAD else name
        x = ftp75_run[col]
        lo, hi = x.min(), x.max()
        margin = 0.1 * max(hi - lo, 1.0)
        # a margin beyond what FTP75 reaches, except at natural bounds (pedals, gear 12)
        assert s.minimum <= lo - margin or (s.minimum == 0 and lo >= 0), (name, lo)
        bounded = {"acc": 1, "brake": 1, "clutch": 1, "gear": 12}
        assert s.maximum >= hi + margin or (name in bounded and s.maximum == bounded[name]), \
            (name, hi)
        # and the raw integer carries the range
        n = s.length
        raw_lo, raw_hi = (-(1 << (n - 1)), (1 << (n - 1)) - 1) if s.is_signed else (0, (1 << n) - 1)
        assert raw_lo * s.scale + s.offset <= s.minimum + 1e-9
        assert raw_hi * s.scale + s.offset >= s.maximum - 1e-9
        # control signals: quantisation below 0.1 % of their range
        if name in CONTROL and name not in ("gear", "clutch"):
            assert s.scale <= 0.005 * (s.maximum - s.minimum)


def test_bus_load_is_at_most_40_percent_at_250_kbit_with_worst_case_stuffing():
    assert frame_bits(8) == 160          # 131 bits + 29 worst-case stuff bits
    assert frame_bits(7) == 150          # PLANT_ROAD: 123 bits + 27
    assert bus_load(DB, 250_000) <= 0.40
    assert bus_load(DB, 500_000) == pytest.approx(bus_load(DB, 250_000) / 2)


@pytest.mark.slow
def test_the_diagnostic_traffic_keeps_the_load_at_most_40_percent_at_250_kbit():
    """DM1 with all 10 DTCs by BAM (a TP.CM and 6 TP.DT a second for its 42 bytes, in
    place of one frame) and a tester's request and response every 200 ms; at its worst,
    a tester every 100 ms, the load is 40.6 % (docs/bus.md)."""
    extra = (6 + 20) * 160 / 250_000
    assert bus_load(DB, 250_000, 10, 0.1) == pytest.approx(bus_load(DB, 250_000) + extra)
    assert bus_load(DB, 250_000, 10, 0.2) <= 0.40
    p = subprocess.run([sys.executable, "-m", "plant_sim", "busload", "--dtcs", "10",
                        "--tester-period", "0.1"], capture_output=True, text=True, timeout=60)
    assert "bus load at 250 kbit/s: 40.6%" in p.stdout
    p = subprocess.run([sys.executable, "-m", "plant_sim", "busload", "--dtcs", "-1"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--dtcs: must be a finite number >= 0" in p.stderr


@pytest.mark.slow
def test_busload_command_prints_both_bitrates():
    p = subprocess.run([sys.executable, "-m", "plant_sim", "busload"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0
    assert "bus load at 250 kbit/s: 38.9%" in p.stdout and "500 kbit/s" in p.stdout


@pytest.mark.slow
def test_a_malformed_dbc_is_refused_with_its_name(tmp_path):
    from truckbus.dbc import DbcError
    bad = tmp_path / "bad.dbc"
    bad.write_text("BO_ 1 X: 8 PLANT\n SG_ a : 0|80@1+ (1,0) [0|1] \"\" ECU\n")
    with pytest.raises(DbcError, match=str(bad)):
        load_database(bad)
    p = subprocess.run([sys.executable, "-m", "plant_sim", "busload", "--dbc", str(bad)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr and str(bad) in p.stderr
