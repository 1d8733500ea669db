"""The ECU sends on the DBC's schedule: each message every GenMsgCycleTime at its
GenMsgStartDelayTime within the period, so one cyclic frame goes on each tick of the
100 ms period and none in a burst; ECU_CANDIDATES and DM1 also go when their content
changes. A schedule the ticks cannot keep is refused by message name."""

from __future__ import annotations

import collections

import cantools
import pytest

from buslib import DB, feed, new_ecu, plant_frames
from truckbus.dbc import ECU, DbcError, messages_from
from truckbus.schedule import due_by_phase, tx_schedule

DT = 0.0125
FAULT_RUN = {"cycle": "ftp75", "seed": 3, "duration_s": 40.0,
             "faults": [{"name": "f_em_R", "start_s": 15.0, "magnitude": 2.0}]}


def test_the_ecus_schedule_is_the_dbcs_one_cyclic_frame_a_tick():
    slots = {s.message.name: s for s in tx_schedule(DB, messages_from(DB, ECU), DT)}
    assert {n: (s.period, s.offset, s.on_change) for n, s in slots.items()} == {
        "ECU_TEST_STATUS_1": (8, 0, False), "ECU_TEST_STATUS_2": (8, 1, False),
        "ECU_TEST_STATUS_3": (8, 2, False), "ECU_TEST_STATUS_4": (8, 3, False),
        "ECU_CANDIDATES": (8, 4, True), "ECU_HEALTH_1": (80, 5, False),
        "ECU_HEALTH_2": (80, 6, False), "DM1": (80, 7, True)}
    phases = due_by_phase(list(slots.values()))
    assert len(phases) == 80 and all(len(due) <= 1 for due in phases)
    assert sum(len(due) for due in phases) == 4 * 10 + 10 + 3


@pytest.mark.slow
def test_a_run_sends_each_message_on_its_ticks_and_the_on_change_ones_when_they_change():
    ecu = new_ecu(1)
    sent = collections.defaultdict(list)            # message: the ticks it went on
    ids = {m.frame_id: m.name for m in messages_from(DB, ECU)}
    for f in feed(ecu, plant_frames(FAULT_RUN)):
        sent[ids[f.arbitration_id]].append(round(f.timestamp / DT))
    ticks = range(ecu.first_tick, ecu.last_tick + 1)
    for n in range(4):
        assert sent[f"ECU_TEST_STATUS_{n + 1}"] == [t for t in ticks if t % 8 == n]
    assert sent["ECU_HEALTH_1"] == [t for t in ticks if t % 80 == 5]
    assert sent["ECU_HEALTH_2"] == [t for t in ticks if t % 80 == 6]
    cyclic = [t for t in ticks if t % 8 == 4]
    changes = sorted(set(sent["ECU_CANDIDATES"]) - set(cyclic))
    assert set(cyclic) <= set(sent["ECU_CANDIDATES"]) and changes     # the fault changes them
    dm1_changes = sorted(set(sent["DM1"]) - {t for t in ticks if t % 80 == 7})
    assert dm1_changes and [d["name"] for d in ecu.report()["dtcs"]] == ["f_em_R"]
    per_tick = collections.Counter(t for times in sent.values() for t in times)
    assert max(per_tick.values()) <= 3                 # a cyclic frame and two on change


def _db(cycle_ms: str, delay_ms: str):
    text = ('VERSION ""\nBS_:\nBU_: ECU_DIAG\n'
            'BO_ 2566856953 STATUS: 8 ECU_DIAG\n SG_ crc : 0|8@1+ (1,0) [0|255] "" ECU_DIAG\n'
            ' SG_ alive_counter : 8|4@1+ (1,0) [0|15] "" ECU_DIAG\n\n'
            'BA_DEF_ BO_ "GenMsgCycleTime" FLOAT 0 65535;\n'
            'BA_DEF_ BO_ "GenMsgStartDelayTime" FLOAT 0 65535;\n'
            'BA_DEF_DEF_ "GenMsgCycleTime" 0;\nBA_DEF_DEF_ "GenMsgStartDelayTime" 0;\n'
            f'BA_ "GenMsgCycleTime" BO_ 2566856953 {cycle_ms};\n'
            f'BA_ "GenMsgStartDelayTime" BO_ 2566856953 {delay_ms};\n')
    return cantools.database.load_string(text, "dbc")


@pytest.mark.parametrize("cycle, delay, says", [
    ("100", "0", None),
    ("30", "0", r"STATUS: GenMsgCycleTime 30 ms is not a whole number of 12.5 ms ticks"),
    ("100", "5", r"STATUS: GenMsgStartDelayTime 5 ms is not a whole number of 12.5 ms ticks"),
    ("100", "100", r"STATUS: GenMsgStartDelayTime 100 ms is not within its GenMsgCycleTime 100 ms"),
    ("0", "0", r"STATUS: no GenMsgCycleTime"),
])
def test_a_schedule_the_ticks_cannot_keep_is_refused_by_name(cycle, delay, says):
    db = _db(cycle, delay)
    if says is None:
        assert [(s.period, s.offset) for s in tx_schedule(db, db.messages, DT)] == [(8, 0)]
        return
    with pytest.raises(DbcError, match=says):
        tx_schedule(db, db.messages, DT)


def test_while_the_plant_is_silent_the_ecus_own_clock_keeps_the_schedule():
    """Ecu.own_tick (live, real-time runs, once the watchdog saw the silence): the
    schedule goes on a tick a tick period; DM1 every 80 ticks, with U0100."""
    ecu = new_ecu(1)
    feed(ecu, plant_frames({"cycle": "ftp75", "seed": 1, "duration_s": 2.0}))
    last = ecu.last_tick
    sent_before = ecu.frames_sent
    ids = {m.frame_id: m.name for m in messages_from(DB, ECU)}
    names = collections.Counter()
    dm1 = []
    ecu.on_silence(0.05)                          # the watchdog, then 2 s of own ticks
    for elapsed in range(4, 164):
        for f in ecu.own_tick(elapsed):
            names[ids[f.arbitration_id]] += 1
            if ids[f.arbitration_id] == "DM1":
                dm1.append(DB.get_message_by_name("DM1").decode(f.data))
    assert names["ECU_TEST_STATUS_1"] == 20 and names["ECU_HEALTH_1"] == 2
    assert names["DM1"] == 2 and all(d["spn_low"] == 639 and d["fmi"] == 9 for d in dm1)
    assert ecu.last_tick == last and ecu.frames_sent == sent_before    # live-only frames
    assert ecu.own_clock_frames == sum(names.values()) + 1             # and on_silence's DM1
