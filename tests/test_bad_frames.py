"""Property: random and mutated frames never crash the ECU, are counted by kind, and
never reach the diagnoser (hypothesis, at least 10 000 frames over the examples)."""

from __future__ import annotations

import can
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from buslib import DB, new_ecu, plant_frames
from ecu_diag.com import signal_bits
from test_bus_contract import Recorder
from truckbus.dbc import PLANT, messages_from
from truckbus.e2e import crc_byte_index, frame_crc

BASE = plant_frames({"cycle": "ftp75", "duration_s": 0.5, "seed": 4})     # 41 ticks
PLANT_IDS = [m.frame_id for m in messages_from(DB, PLANT)]
CRC_AT = {m.frame_id: crc_byte_index(m) for m in messages_from(DB, PLANT)}
LENGTH = {m.frame_id: m.length for m in messages_from(DB, PLANT)}
DBC_IDS = {m.frame_id for m in DB.messages}
GENUINE = {}
for f in BASE:
    for k, v in DB.decode_message(f.arbitration_id, f.data).items():
        GENUINE.setdefault(k, set()).add(v)
SIGNAL_BIT = signal_bits(messages_from(DB, PLANT))
EXAMPLES = 60
COUNT = {"frames": 0}

action = st.sampled_from(["keep"] * 6 + ["flip", "dlc", "unknown", "duplicate", "garbage", "drop"])


def _msg(arb, data, ext=True):
    return can.Message(arbitration_id=arb, data=data, is_extended_id=ext)


@pytest.mark.slow
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.data())
def test_random_and_mutated_frames_never_crash_and_never_reach_the_diagnoser(data):
    stream, must_refuse, lucky_garbage = [], 0, 0
    for f in BASE:
        a = data.draw(action)
        raw = bytes(f.data)
        if a == "keep":
            stream.append(f)
        elif a == "flip":                       # a burst of <= 8 bits: CRC-8 detects it
            i = data.draw(st.integers(0, len(raw) - 1))
            x = data.draw(st.integers(1, 255))
            stream.append(_msg(f.arbitration_id, raw[:i] + bytes([raw[i] ^ x]) + raw[i + 1:]))
            must_refuse += 1
        elif a == "dlc":
            n = data.draw(st.sampled_from([n for n in (0, 1, 4, 7, 8) if n != len(raw)]))
            stream.append(_msg(f.arbitration_id, raw[:n]))
            must_refuse += 1
        elif a == "unknown":
            arb = data.draw(st.integers(0, (1 << 29) - 1).filter(lambda i: i not in DBC_IDS))
            stream.append(_msg(arb, data.draw(st.binary(min_size=0, max_size=8))))
            stream.append(f)
            must_refuse += 1
        elif a == "duplicate":
            stream += [f, f]
            must_refuse += 1
        elif a == "garbage":
            arb = data.draw(st.sampled_from(PLANT_IDS))
            junk = data.draw(st.binary(min_size=LENGTH[arb], max_size=LENGTH[arb]))
            if junk[CRC_AT[arb]] == frame_crc(junk, CRC_AT[arb]):
                lucky_garbage += 1               # a valid CRC by chance (1 in 256)
            stream += [_msg(arb, junk), f]
        # "drop": the frame is lost
    COUNT["frames"] += len(stream)
    rec = Recorder()
    ecu = new_ecu(diagnoser=rec)
    for f in stream:
        ecu.on_frame(f)                         # never raises
    ecu.finish()
    h = ecu.report()["health"]
    refused = sum(h[k] for k in ("unknown_id", "bad_dlc", "bad_crc", "bad_counter", "out_of_range"))
    assert refused >= must_refuse
    assert refused <= len(stream) - len(rec.seen)     # every tick had at least one good frame
    if not lucky_garbage:
        for inputs, usable in rec.seen:          # what the diagnoser may use is genuine
            for k, v in inputs.items():
                if SIGNAL_BIT[k] & usable:
                    assert v in GENUINE[k], (k, v)


@pytest.mark.slow
def test_the_property_saw_at_least_10000_frames():
    # runs after the property test in this module (pytest keeps file order)
    assert COUNT["frames"] >= 10_000, COUNT
