"""Frames: end-to-end protection, checks by kind, tick assembly, timeouts and the
communication DTC, and the same ECU output over any transport."""

from __future__ import annotations

import can
import pytest

from buslib import DB, feed, new_ecu, plant_frames
from ecu_diag.dem import CONFIRMED, TEST_FAILED
from truckbus.codec import Checker
from truckbus.dbc import PLANT, messages_from
from truckbus.e2e import crc8_sae_j1850

N = len(messages_from(DB, PLANT))          # the plant's frames of a tick, as the DBC has them

RUN = {"cycle": "ftp75", "duration_s": 30.0, "seed": 2}


@pytest.fixture(scope="module")
def frames():
    return plant_frames(RUN)


def test_crc8_is_sae_j1850_with_its_check_value():
    assert crc8_sae_j1850(b"123456789") == 0x4B
    assert crc8_sae_j1850(b"") == 0x00


@pytest.mark.slow
def test_every_plant_message_a_tick_decodes_to_the_sent_values_within_resolution(frames):
    assert N == 7 and len(frames) == N * (30 * 80 + 1)
    assert [f.arbitration_id for f in frames[:N]] == [m.frame_id for m in messages_from(DB, PLANT)]
    checker = Checker(messages_from(DB, PLANT))
    for f in frames[:600]:
        c = checker.check(f)
        assert c.refusal is None
    first = DB.decode_message(frames[0].arbitration_id, frames[0].data)
    assert first["tick"] == 0 and first["alive_counter"] == 0


def test_a_clean_stream_is_accepted_whole(frames):
    ecu = new_ecu()
    feed(ecu, frames)
    r = ecu.report()
    assert r["ticks"] == 30 * 80 + 1 and r["first_tick"] == 0 and r["last_tick"] == 2400
    assert all(r["health"][k] == 0 for k in ("unknown_id", "bad_dlc", "bad_crc",
                                             "bad_counter", "out_of_range", "timeouts"))
    assert r["dtcs"] == []


def _mutate(f: can.Message, **kw) -> can.Message:
    d = dict(arbitration_id=f.arbitration_id, data=bytes(f.data), is_extended_id=True)
    d.update(kw)
    return can.Message(**d)


@pytest.mark.parametrize("kind, make", [
    ("unknown_id", lambda f: _mutate(f, arbitration_id=0x0CFF9903)),
    ("unknown_id", lambda f: _mutate(f, arbitration_id=0x123, is_extended_id=False)),
    ("bad_dlc", lambda f: _mutate(f, data=bytes(f.data)[:7])),
    ("bad_crc", lambda f: _mutate(f, data=bytes([f.data[0] ^ 0x01]) + bytes(f.data)[1:])),
    ("bad_crc", lambda f: _mutate(f, data=bytes(f.data)[:5] + bytes([f.data[5] ^ 0x80]) + bytes(f.data)[6:])),
])
def test_bad_frames_are_counted_by_kind_and_not_used(frames, kind, make):
    ecu = new_ecu()
    bad = make(frames[N * 100 + 2])
    stream = frames[:N * 100 + 2] + [bad] + frames[N * 100 + 2:]
    feed(ecu, stream)
    h = ecu.report()["health"]
    assert h[kind] == 1
    assert sum(h[k] for k in ("unknown_id", "bad_dlc", "bad_crc", "bad_counter",
                              "out_of_range")) == 1


@pytest.mark.slow
def test_repeated_and_skipped_counters_are_refused(frames):
    ecu = new_ecu()
    i = N * 50
    stream = frames[:i + N] + [frames[i + 3]] + frames[i + N:]     # tick 50's frame again
    feed(ecu, stream)
    assert ecu.report()["health"]["bad_counter"] == 1
    ecu = new_ecu()
    stream = [f for j, f in enumerate(frames) if j != i + N + 3]      # tick 51 loses a frame
    feed(ecu, stream)
    assert ecu.report()["health"]["bad_counter"] == 1                # seen at tick 52


def test_out_of_range_raw_value_is_refused(frames):
    from truckbus.codec import Encoder
    m = DB.get_message_by_name("PLANT_DRIVER")
    vals = DB.decode_message(m.frame_id, frames[N * 10 + 5].data)
    vals["gear"] = 15                                   # 4 bits carry 15; the range is 0..12
    enc = Encoder([m])
    enc._limits[m.frame_id]["gear"] = (0, 15)   # a sender that does not saturate
    bad = enc.encode(m, vals, int(vals["alive_counter"]))
    ecu = new_ecu()
    stream = frames[:N * 10 + 5] + [bad] + frames[N * 10 + 6:]
    feed(ecu, stream)
    assert ecu.report()["health"]["out_of_range"] == 1


class Recorder:
    """A diagnoser that records what it is given."""
    n_tests = 0

    def __init__(self):
        self.seen = []

    def init_state(self):
        return {}

    def step(self, state, inputs, usable):
        from ecu_diag.diagnoser import Outputs
        self.seen.append((dict(inputs), usable))
        return Outputs([])


def test_a_message_missing_for_more_than_3_ticks_suspends_its_signals_and_sets_u0100(frames):
    rec = Recorder()
    ecu = new_ecu(diagnoser=rec)
    lost = DB.get_message_by_name("PLANT_BATTERY").frame_id
    gap = range(N * 1000, N * 1040)                       # ticks 1000..1039
    stream = [f for j, f in enumerate(frames) if not (j in gap and f.arbitration_id == lost)]
    out = feed(ecu, stream)
    r = ecu.report()
    assert r["health"]["timeouts"] == 1 and r["health"]["bad_counter"] == 0
    (dtc,) = r["dtcs"]
    assert dtc["uds"] == "C10000" and dtc["spn"] == 639 and dtc["fmi"] == 9
    events = [(e["tick"], e["event"]) for e in dtc["events"]]
    assert events[:2] == [(1003, "set"), (1003, "confirmed")] and events[2] == (1040, "cleared")
    assert int(dtc["status"], 16) & CONFIRMED and not int(dtc["status"], 16) & TEST_FAILED
    battery = ecu.com.bits["PLANT_BATTERY"]
    suspended = [usable for (_, usable) in rec.seen[1003:1040]]
    assert all(not u & battery for u in suspended)
    assert rec.seen[1040][1] & battery and rec.seen[1002][1] & battery
    # DM1 carries the U-code while it is active, on change and every second
    dm1 = DB.get_message_by_name("DM1")
    spns = [DB.decode_message(f.arbitration_id, f.data)["spn_low"]
            for f in out if f.arbitration_id == dm1.frame_id]
    assert 639 in spns and spns[-1] == 0


@pytest.mark.slow
def test_ecu_output_is_the_same_over_a_virtual_bus_as_fed_directly(frames):
    direct = [(f.arbitration_id, bytes(f.data)) for f in feed(new_ecu(), frames)]
    channel = "test-transport"
    with can.Bus(interface="virtual", channel=channel) as plant, \
         can.Bus(interface="virtual", channel=channel) as ecu_bus, \
         can.Bus(interface="virtual", channel=channel) as tap:
        ecu = new_ecu()
        got = []
        for f in frames:
            plant.send(f)
            while (msg := ecu_bus.recv(0)) is not None:
                for out in ecu.on_frame(msg):
                    ecu_bus.send(out)
                    got.append((out.arbitration_id, bytes(out.data)))
        got += [(o.arbitration_id, bytes(o.data)) for o in ecu.finish()]
        seen = 0
        while tap.recv(0) is not None:
            seen += 1
    assert got == direct and len(direct) > 300
    assert seen == len(frames) + len(got)        # the tap saw plant and ECU frames


def test_a_message_missing_from_the_first_tick_does_not_crash_the_diagnosis(frames):
    em = DB.get_message_by_name("PLANT_EM").frame_id
    stream = [f for j, f in enumerate(frames) if not (j < N * 20 and f.arbitration_id == em)]
    ecu = new_ecu(1)
    feed(ecu, stream)
    r = ecu.report()
    assert r["ticks"] == 2401 and r["health"]["timeouts"] == 1


def test_a_whole_bus_outage_is_counted_and_raises_u0100(frames):
    stream = frames[:N * 100] + frames[N * 111:]          # ticks 100..110 never come
    ecu = new_ecu(1)
    feed(ecu, stream)
    r = ecu.report()
    assert r["health"]["outages"] == 1 and r["health"]["timeouts"] == N
    (dtc,) = [d for d in r["dtcs"] if d["uds"] == "C10000"]
    assert [(e["tick"], e["event"]) for e in dtc["events"]][:1] == [(103, "set")]
    assert dtc["events"][-1]["event"] == "cleared"
