"""ECU Com in C (src/com.c through binding.CCom) against ecu_diag.com.Com, frame by frame:
every frame completes the same ticks in both, and the refusal counters, timeouts, outages
and tick counts agree; so do the C's ticks of the same frames handed on in bursts. On a
short plant run's frames as the plant sends them, and with
frames dropped (a message past the timeout, a whole outage, the tick-carrying frame, a
start mid-tick), corrupted (CRC, DLC, alive counter, ranges, unknown ids, ECU traffic,
remote and error frames), reordered within a tick, across a plant restart and the 2^20
wrap of the tick number, and under hypothesis' mutations of all of these.

The double build gives the Python's Tick objects exactly. The float build gives the same
ticks but for the values: it decodes raw * scale in float, two roundings (the scale's and
the product's), so a value is within 2^-23 relative of the Python's double (measured
8.0e-8 on the plant run, U_batt_a), and every integer signal exactly. Both builds check the
ranges on the raw integers, so they refuse exactly the frames the Python refuses."""

from __future__ import annotations

import functools
import itertools
import random
import struct

import can
import cantools
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ecu_diag.calibration import load_calibration
from ecu_diag.com import TICK_MOD, Com
from ecu_diag.core import generate
from ecu_diag.core.binding import Core
from plant_sim.publisher import Publisher
from plant_sim.scenario import build
from plant_sim.simulator import Simulator
from truckbus.dbc import ECU, PLANT, DbcError, load_database, messages_from
from truckbus.e2e import crc_byte_index, frame_crc

DB = load_database()
TIMEOUT = load_calibration()["com"]["timeout_ticks"]
PLANT_MESSAGES = messages_from(DB, PLANT)
ECU_MESSAGES = messages_from(DB, ECU)
DBC_IDS = {m.frame_id for m in DB.messages}
RUN = {"cycle": "ftp75", "duration_s": 20.0, "seed": 4}          # 1601 ticks
FLOAT_RTOL = 2.0 ** -23                     # two roundings to float: the scale and the product


@functools.cache
def _rows() -> tuple[list[str], list[str], list[tuple[int, tuple]]]:
    """The plant run's tick rows, simulated once."""
    sim = Simulator(build("com", RUN))
    rows = []
    while not sim.done:
        k = sim.k
        rows.append((k, sim.step()))
    return sim.names, sim.sensor_names, rows


def ticks_of(first_tick: int = 0, n: int | None = None) -> list[list[can.Message]]:
    """The run's first n ticks' frames, tick by tick as the plant sends them (its alive
    counter from 0), their tick numbers counting from first_tick."""
    names, sensors, rows = _rows()
    pub = Publisher(DB, names, sensors)
    return [pub.frames(first_tick + k, row[0], row) for k, row in rows[:n]]


@functools.cache
def _base(first_tick: int, n: int) -> tuple[tuple[can.Message, ...], ...]:
    return tuple(tuple(t) for t in ticks_of(first_tick, n))


def flat(ticks) -> list[can.Message]:
    return [f for t in ticks for f in t]


def _msg(arb: int, data: bytes, ext: bool = True, **kw) -> can.Message:
    return can.Message(arbitration_id=arb, data=data, is_extended_id=ext, **kw)


def with_crc(m, data: bytes) -> bytes:
    i = crc_byte_index(m)
    return data[:i] + bytes([frame_crc(data, i)]) + data[i + 1:]


def with_raw(f: can.Message, **raw: int) -> can.Message:
    """f with signals set to raw values, its CRC made good again."""
    m = DB.get_message_by_frame_id(f.arbitration_id)
    values = {**m.decode(bytes(f.data), scaling=False, decode_choices=False), **raw}
    return _msg(f.arbitration_id, with_crc(m, bytes(m.encode(values, scaling=False, strict=False))))


def _raw_span(s) -> tuple[int, int]:
    n = s.length
    return (-(1 << (n - 1)), (1 << (n - 1)) - 1) if s.is_signed else (0, (1 << n) - 1)


def _raw_limits(s) -> tuple[int, int]:
    """The raw values nearest the signal's DBC minimum and maximum."""
    return round((s.minimum - s.offset) / s.scale), round((s.maximum - s.offset) / s.scale)


def beyond_range(s) -> list[int]:
    """Raw values the bits carry beyond the signal's range."""
    lo, hi = _raw_span(s)
    rlo, rhi = _raw_limits(s)
    return [r for r in (rlo - 1, rhi + 1, lo, hi)
            if lo <= r <= hi and not s.minimum <= r * s.scale + s.offset <= s.maximum]


def f32(x: float) -> float:
    return struct.unpack("f", struct.pack("f", x))[0]


def same_ticks(numeric: str, c: list, p: list, where: str) -> None:
    assert len(c) == len(p), f"{where}: C {len(c)} ticks, Python {len(p)}"
    if numeric == "double":
        assert c == p, where
        return
    for ct, pt in zip(c, p):
        assert (ct.tick, ct.fresh, ct.timed_out, ct.outage_from) == (
            pt.tick, pt.fresh, pt.timed_out, pt.outage_from), where
        assert list(ct.values) == list(pt.values), where
        for k, v in pt.values.items():
            assert abs(ct.values[k] - v) <= FLOAT_RTOL * abs(v), (
                f"{where}: {k} C {ct.values[k]!r}, Python {v!r}")


def run_both(core: Core, frames, timeout: int = TIMEOUT) -> tuple[Com, list]:
    """Both Coms over the frames, frame by frame and at the flush, and the C's also in
    bursts; the Python's Com and its ticks."""
    py, c = Com(DB, timeout), core.com(timeout)
    ticks = []
    for i, f in enumerate(frames):
        got = py.receive(f)
        same_ticks(core.numeric, c.receive(f), got, f"frame {i} ({f.arbitration_id:x})")
        ticks += got
    got = py.flush()
    same_ticks(core.numeric, c.flush(), got, "flush")
    ticks += got
    assert (c.refused, c.timeouts, c.outages, c.ticks) == (
        py.refused, py.timeouts, py.outages, py.ticks)
    # the same frames in bursts of 1 to 40 (more than a call of the C takes), as
    # ecu-diag run hands them on: the same ticks and counters
    burst, in_bursts, i = core.com(timeout), [], 0
    for n in itertools.cycle([1, 6, 40, 3, 13, 7]):
        if i >= len(frames):
            break
        in_bursts += burst.receive_frames(frames[i:i + n])
        i += n
    in_bursts += burst.flush()
    same_ticks(core.numeric, in_bursts, ticks, "in bursts")
    assert (burst.refused, burst.timeouts, burst.outages, burst.ticks) == (
        py.refused, py.timeouts, py.outages, py.ticks)
    return py, ticks


NUMERIC = pytest.mark.parametrize("numeric", ["double", "float"])


def test_the_library_orders_messages_and_values_as_com_does(cores):
    com = Com(DB, TIMEOUT)
    for core in cores.values():
        assert core.com_messages == com.names
        assert core.com_values == list(com.values)


@NUMERIC
def test_a_plant_run_gives_the_same_ticks(cores, numeric):
    py, ticks = run_both(cores[numeric], flat(ticks_of()))
    assert len(ticks) == len(_rows()[2]) and not any(py.refused.values())
    assert all(t.fresh == frozenset(py.names) and not t.timed_out for t in ticks)


@NUMERIC
def test_a_message_missing_past_the_timeout_times_out_alike(cores, numeric):
    ticks = ticks_of(n=200)
    for t in ticks[100:100 + TIMEOUT + 4]:
        t[3:4] = []                                       # PLANT_EM
    py, out = run_both(cores[numeric], flat(ticks))
    assert py.timeouts == 1 and sum("PLANT_EM" in t.timed_out for t in out) == 4
    assert py.refused["bad_counter"] == 0                # its sequence restarted


@NUMERIC
def test_an_outage_of_whole_ticks_is_the_same_outage(cores, numeric):
    """PLANT_EM timed out first, then every tick lost: five more timeouts."""
    ticks = ticks_of(n=200)
    for t in ticks[90:100]:
        t[3:4] = []
    del ticks[100:100 + TIMEOUT + 5]
    py, out = run_both(cores[numeric], flat(ticks))
    assert py.outages == 1 and [t.outage_from for t in out if t.outage_from] == [100 + TIMEOUT]
    assert py.timeouts == len(PLANT_MESSAGES)


@NUMERIC
@pytest.mark.parametrize("after", [1, 16])
def test_a_tick_without_its_number_is_numbered_from_the_counter(cores, numeric, after):
    """Tick 49 + after comes without its first frame (the tick number): one tick after the
    last, or 16 (the counter where it was): ticks 50 .. 63 lost, tick 64's frames refused
    for their skipped counters (the checker keeps them), tick 65 numbered 49 + 16."""
    ticks = ticks_of(n=100)
    del ticks[50:50 + after - 2]
    del ticks[50 + (after > 1)][0]
    py, out = run_both(cores[numeric], flat(ticks))
    assert [t.tick for t in out] == [k for k in range(100) if not 50 <= k < 50 + after - 1]
    # and the next tick's first frame: its message skipped a counter
    assert py.refused["bad_counter"] == len(PLANT_MESSAGES) * (after > 1) + 1


@NUMERIC
def test_an_ecu_started_mid_tick_drops_that_tick_alike(cores, numeric):
    py, out = run_both(cores[numeric], flat(ticks_of(n=20))[2:])
    assert out[0].tick == 1


@NUMERIC
def test_corrupted_frames_are_refused_alike(cores, numeric):
    ticks = ticks_of(n=120)
    f = ticks[10][1]
    ticks[10][1] = _msg(f.arbitration_id, f.data[:5] + bytes([f.data[5] ^ 0x21]) + f.data[6:])
    ticks[20][2] = _msg(ticks[20][2].arbitration_id, bytes(ticks[20][2].data)[:7])
    ticks[25][2] = _msg(ticks[25][2].arbitration_id, bytes(ticks[25][2].data) + b"\0")
    del ticks[30][4]                                      # PLANT_TORQUE_REQ skips a counter
    ticks[40][3] = with_raw(ticks[40][3], U_em=32767)     # 655.34 V: beyond 600
    ticks[41][5] = with_raw(ticks[41][5], gear=13)        # beyond 12
    ticks[50].insert(2, _msg(0x1ABCDEF, bytes(8)))        # unknown id
    ticks[51].insert(2, _msg(ticks[51][0].arbitration_id, ticks[51][0].data, ext=False))
    ticks[52].insert(0, _msg(ticks[52][0].arbitration_id, b"", is_remote_frame=True))
    ticks[53].insert(1, _msg(0, b"", is_error_frame=True))
    ticks[60].insert(3, _msg(ECU_MESSAGES[0].frame_id, bytes(8)))            # ECU traffic
    ticks[61].insert(3, _msg(ECU_MESSAGES[1].frame_id, bytes(3), ext=False))
    py, _ = run_both(cores[numeric], flat(ticks))
    # a frame refused before its counter is read makes its message's next frame skip one
    assert py.refused == {"unknown_id": 5, "bad_dlc": 2, "bad_crc": 1, "bad_counter": 4,
                          "out_of_range": 2}


@NUMERIC
def test_frames_reordered_within_their_tick_give_the_same_ticks(cores, numeric):
    ticks = ticks_of(n=300)
    shuffle = random.Random(7).shuffle
    for t in ticks:
        shuffle(t)
    run_both(cores[numeric], flat(ticks))


@NUMERIC
def test_a_plant_restart_starts_a_new_sequence_alike(cores, numeric):
    """The restarted plant's first tick is refused for its counters (the checker keeps the
    old sequence's), its next ticks number from 1 again, and a message missing from the
    first of them has not been seen since the restart: timed out."""
    again = ticks_of(n=150)
    del again[1][3]
    py, out = run_both(cores[numeric], flat(ticks_of(n=150)) + flat(again))
    assert [t.tick for t in out] == list(range(150)) + list(range(1, 150))
    assert out[150].timed_out == {"PLANT_EM"} and not out[151].timed_out


@NUMERIC
@pytest.mark.parametrize("lost", [0, 2])
def test_tick_numbers_unwrap_past_2_20_alike(cores, numeric, lost):
    """Through the wrap, and with the wrap's ticks lost (the tick after refused for its
    counters)."""
    ticks = ticks_of(first_tick=TICK_MOD - 100, n=300)
    del ticks[99:99 + lost]
    py, out = run_both(cores[numeric], flat(ticks))
    assert out[-1].tick == TICK_MOD + 199 and len(out) == 300 - lost - (lost > 0)


@NUMERIC
def test_the_range_decision_is_the_pythons_at_every_edge(cores, numeric):
    """Each signal's raw values next to its DBC minimum and maximum and at its bits'
    ends: refused or taken as the Python's, values equal; both decisions occur."""
    first = ticks_of(n=1)[0]
    seen = set()
    for k, m in enumerate(PLANT_MESSAGES):
        for s in m.signals:
            lo, hi = _raw_span(s)
            rlo, rhi = _raw_limits(s)
            for r in {lo, hi, rlo - 1, rlo, rlo + 1, rhi - 1, rhi, rhi + 1}:
                if not lo <= r <= hi or s.name in ("alive_counter", "crc"):
                    continue
                frames = ([first[0]] if k else []) + [with_raw(first[k], **{s.name: r})]
                py, _ = run_both(cores[numeric], frames)
                seen.add(py.refused["out_of_range"])
    assert seen == {0, 1}


@NUMERIC
@settings(max_examples=150, deadline=None, derandomize=True)
@given(data=st.data())
def test_any_payload_with_a_good_crc_decodes_to_the_pythons_values(cores, numeric, data):
    m = data.draw(st.sampled_from(PLANT_MESSAGES))
    k = PLANT_MESSAGES.index(m)
    first = _base(0, 1)[0]
    payload = data.draw(st.binary(min_size=m.length, max_size=m.length))
    f = with_raw(_msg(m.frame_id, payload), alive_counter=0)
    run_both(cores[numeric], ([first[0]] if k else []) + [f])


ACTIONS = (["keep"] * 8 + ["flip", "dlc", "unknown", "standard", "remote", "ecu", "duplicate",
                           "garbage", "range", "drop", "swap", "gap", "restart"])


@pytest.mark.slow
@NUMERIC
@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_mutated_streams_give_the_same_ticks(cores, numeric, data):
    """Hypothesis mutates a second of frames (from tick 0, or across the 2^20 wrap) frame
    by frame; the timeout is 0 to 5 ticks."""
    start = data.draw(st.sampled_from([0, TICK_MOD - 40]))
    base = flat(_base(start, 81))
    restart = flat(_base(0, 8))
    timeout = data.draw(st.integers(0, 5))
    stream, i = [], 0
    while i < len(base):
        f, a = base[i], data.draw(st.sampled_from(ACTIONS))
        raw, m = bytes(f.data), DB.get_message_by_frame_id(f.arbitration_id)
        i += 1
        if a == "keep":
            stream.append(f)
        elif a == "flip":
            j = data.draw(st.integers(0, len(raw) - 1))
            stream.append(_msg(f.arbitration_id, raw[:j] + bytes([raw[j] ^ data.draw(
                st.integers(1, 255))]) + raw[j + 1:]))
        elif a == "dlc":
            stream.append(_msg(f.arbitration_id, raw[:data.draw(st.sampled_from([0, 1, 7]))]
                               if data.draw(st.booleans()) else raw + b"\xff"))
        elif a == "unknown":
            arb = data.draw(st.integers(0, (1 << 29) - 1).filter(lambda x: x not in DBC_IDS))
            stream += [_msg(arb, data.draw(st.binary(max_size=8))), f]
        elif a == "standard":
            stream += [_msg(f.arbitration_id, raw, ext=False), f]
        elif a == "remote":
            stream += [_msg(f.arbitration_id, b"", is_remote_frame=True)
                       if data.draw(st.booleans()) else _msg(0, b"", is_error_frame=True), f]
        elif a == "ecu":
            e = data.draw(st.sampled_from(ECU_MESSAGES))
            stream += [_msg(e.frame_id, data.draw(st.binary(max_size=8)),
                            ext=data.draw(st.booleans())), f]
        elif a == "duplicate":
            stream += [f, f]
        elif a == "garbage":
            stream += [_msg(f.arbitration_id, data.draw(st.binary(min_size=8, max_size=8))), f]
        elif a == "range":
            s = data.draw(st.sampled_from(m.signals))
            out = beyond_range(s) if s.name not in ("crc", "alive_counter") else []
            stream.append(with_raw(f, **{s.name: data.draw(st.sampled_from(out))}) if out else f)
        elif a == "swap" and i < len(base):
            stream += [base[i], f]
            i += 1
        elif a == "gap":                                  # this frame and up to 8 ticks' more
            i += data.draw(st.integers(0, 8 * len(PLANT_MESSAGES)))
        elif a == "restart":
            stream += restart + [f]
        # "drop": the frame is lost
    run_both(cores[numeric], stream, timeout)


def test_the_float_builds_values_differ_by_their_rounding_to_float_only(cores):
    """On the plant run: within 2^-23 relative of the Python's, integer signals exactly."""
    py, com, p, c = Com(DB, TIMEOUT), cores["float"].com(TIMEOUT), [], []
    for f in flat(ticks_of()):
        p += py.receive(f)
        c += com.receive(f)
    assert len(c) == len(p) == len(_rows()[2])
    worst = {k: max(abs(ct.values[k] - pt.values[k]) / abs(pt.values[k]) if pt.values[k] else
                    abs(ct.values[k]) for ct, pt in zip(c, p)) for k in p[0].values}
    print(f"\nfloat Com: largest relative difference {max(worst.values()):.3g} "
          f"({max(worst, key=worst.get)})")
    assert 0.0 < max(worst.values()) <= FLOAT_RTOL, worst
    integers = {s.name for m in PLANT_MESSAGES for s in m.signals
                if isinstance(s.scale, int) and isinstance(s.offset, int)}
    assert all(worst[k] == 0.0 for k in integers & set(worst)), worst


def test_the_raw_range_checks_accept_exactly_what_the_pythons_checker_accepts():
    """Every raw value of every plant signal of up to 16 bits: within the generated raw
    limits exactly when its decode is within the DBC's [minimum, maximum] (the Checker's
    test), so the C refuses out_of_range exactly as the Python does."""
    from ecu_diag.core.generate import raw_limits
    for m in PLANT_MESSAGES:
        for s in m.signals:
            lo, hi, lo_bits, hi_bits = raw_limits(m, s)
            if s.length > 16:
                continue                        # the 20-bit tick: its whole range is in range
            for raw in range(lo_bits, hi_bits + 1):
                v = s.conversion.raw_to_scaled(raw)
                inside = (s.minimum is None or v >= s.minimum) and (s.maximum is None or v <= s.maximum)
                assert (lo <= raw <= hi) == inside, (m.name, s.name, raw, v)


def test_a_counter_the_c_cannot_take_exactly_is_refused_by_the_generator():
    db = cantools.database.load_string(
        'VERSION ""\nBS_:\nBU_: PLANT ECU_DIAG\nBO_ 2365526019 A: 8 PLANT\n'
        ' SG_ crc : 0|8@1+ (1,0) [0|255] "" ECU_DIAG\n'
        ' SG_ alive_counter : 8|8@1+ (1,0) [0|255] "" ECU_DIAG\n', "dbc")
    with pytest.raises(DbcError, match=r"A\.alive_counter: .* 4 bits"):
        generate.com(db, "")
