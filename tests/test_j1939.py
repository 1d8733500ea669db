"""J1939 diagnostics (ecu_diag.j1939): DM1 and DM2 of several DTCs by TP.BAM, checked
against bytes worked by hand from J1939-21's TP.CM and TP.DT formats and J1939-73's DTC,
and decoded by an independent receiver, python-can-j1939 (its J1939-21 reassembly and its
DM1 parser, driven without its thread); DM2 and DM11 on request, ACK and NACK."""

from __future__ import annotations

import can
import cantools
import j1939
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.view.dm1 import Dm1Receiver
from ecu_diag.calibration import load_calibration
from ecu_diag.dem import Dtc
from ecu_diag.j1939 import J1939Diag, dtc_values
from truckbus.dbc import DEFAULT_DBC, PLANT, DbcError, load_database, messages_from
from truckbus.packer import Packer

DB = load_database()
TICK_S = load_calibration()["com"]["tick_period"]
DM1 = DB.get_message_by_name("DM1")
LAMPS = {"protect_lamp": 0, "amber_warning_lamp": 1, "red_stop_lamp": 0, "malfunction_lamp": 0,
         "flash_lamps": 0xFF}
LAMP_BYTES = [0x04, 0xFF]                        # amber on (bits 3-4 of byte 1), no flash
TESTER = 0xF1
CM_ID, DT_ID, ACK_ID = 0x1CECFFF9, 0x1CEBFFF9, 0x18E8FFF9
OCCURRENCES: dict[str, int] = {}                 # the test DTCs' counts, by name


def _dtc(spn: int, fmi: int, occurrences: int, name: str = "") -> Dtc:
    d = Dtc(name or f"spn{spn}", 0, spn, fmi, 0, "")
    OCCURRENCES[d.name] = occurrences
    return d


# SPNs that use all 19 bits, by hand (J1939-73, conversion method 0): SPN bits 1-8, 9-16,
# then FMI in bits 1-5 and SPN bits 17-19 in bits 6-8, then OC in bits 1-7, CM bit 8
A = _dtc(520192, 31, 1)         # 0x7F000: 00 F0 (7 << 5 | 31) 01
B = _dtc(639, 12, 200)          # 0x0027F: 7F 02 0C, OC held at 126 (7E)
C = _dtc(524287, 0, 5)          # 0x7FFFF: FF FF E0 05
D = _dtc(628, 2, 0)             # 0x00274: 74 02 02, OC at least 1
BYTES = {A.name: [0x00, 0xF0, 0xFF, 0x01], B.name: [0x7F, 0x02, 0x0C, 0x7E],
         C.name: [0xFF, 0xFF, 0xE0, 0x05], D.name: [0x74, 0x02, 0x02, 0x01]}


class Memory:
    """The calls on_request makes of the event memory."""

    def __init__(self, active=(), previous=()):
        self.active_dtcs, self.previous, self.clears = list(active), list(previous), 0

    def active(self):
        return list(self.active_dtcs)

    def previously_active(self):
        return list(self.previous)

    def clear_active(self):
        self.clears += 1
        self.active_dtcs = []

    def occurrences(self, name):
        return OCCURRENCES[name]


def _bam_to_the_end(diag: J1939Diag, first: list, tick: int) -> list[tuple[int, can.Message]]:
    """(tick, frame) of a BAM's TP.CM ``first`` sent at ``tick`` and of every TP.DT, calling
    ``due`` on every tick as the ECU does."""
    out = [(tick, f) for f in first]
    while diag.busy:
        tick += 1
        out += [(tick, f) for f in diag.due(tick)]
    return out


def _request(pgn: int, dest: int = 0xF9, dlc: int = 3) -> can.Message:
    return can.Message(arbitration_id=0x18EA0000 | dest << 8 | TESTER, is_extended_id=True,
                       data=pgn.to_bytes(3, "little")[:dlc])


def _dm1(diag: J1939Diag, dtcs: list[Dtc], tick: int) -> list | None:
    return diag.dm1(dtcs, LAMPS, tick, OCCURRENCES.__getitem__)


def _single_dm1(d: Dtc | None) -> bytes:
    """The ECU's own DM1 frame for at most one DTC (ecu.Ecu._dm1_values)."""
    values = (dtc_values(d, OCCURRENCES[d.name]) if d else
              dict(spn_low=0, spn_high=0, fmi=0, occurrence_count=0, spn_conversion=0))
    return Packer([DM1]).pack(DM1, {**LAMPS, **values}, 3)


# -- BAM framing, by hand ---------------------------------------------------------------
def test_two_dtcs_go_as_a_bam_of_two_packets_4_ticks_apart_the_last_padded():
    diag = J1939Diag(DB, TICK_S)
    sent = _bam_to_the_end(diag, _dm1(diag, [A, B], 800), 800)
    payload = LAMP_BYTES + BYTES[A.name] + BYTES[B.name]                  # 10 bytes
    assert [(t, f.arbitration_id, list(f.data)) for t, f in sent] == [
        (800, CM_ID, [32, 10, 0, 2, 0xFF, 0xCA, 0xFE, 0x00]),           # BAM, 10 B, 2 packets
        (804, DT_ID, [1] + payload[:7]),
        (808, DT_ID, [2] + payload[7:] + [0xFF] * 4)]
    assert all(f.is_extended_id and f.timestamp == t * TICK_S for t, f in sent)
    assert diag.gap_ticks * TICK_S == 0.050


def test_three_dtcs_fill_two_packets_exactly_with_no_padding():
    diag = J1939Diag(DB, TICK_S)
    sent = _bam_to_the_end(diag, _dm1(diag, [A, B, C], 0), 0)
    payload = LAMP_BYTES + BYTES[A.name] + BYTES[B.name] + BYTES[C.name]  # 14 bytes
    assert [(t, list(f.data)) for t, f in sent] == [
        (0, [32, 14, 0, 2, 0xFF, 0xCA, 0xFE, 0x00]), (4, [1] + payload[:7]),
        (8, [2] + payload[7:])]


def test_sequence_numbers_count_from_1_over_many_packets():
    dtcs = [_dtc(100 + k, 3, 1) for k in range(20)]          # 82 bytes: 12 packets
    diag = J1939Diag(DB, TICK_S)
    sent = _bam_to_the_end(diag, _dm1(diag, dtcs, 10), 10)
    assert list(sent[0][1].data[:4]) == [32, 82, 0, 12]
    assert [f.data[0] for _, f in sent[1:]] == list(range(1, 13))
    assert [t for t, _ in sent] == [10 + 4 * k for k in range(13)]
    assert list(sent[-1][1].data[6:]) == [0xFF, 0xFF]      # 82 = 11 * 7 + 5


def test_at_most_one_dtc_is_not_a_bam():
    diag = J1939Diag(DB, TICK_S)
    assert _dm1(diag, [], 0) is None and _dm1(diag, [A], 0) is None
    assert not diag.busy and diag.due(100) == []


def test_a_dm1_while_a_bam_is_under_way_is_skipped_and_the_next_one_goes():
    diag = J1939Diag(DB, TICK_S)
    _dm1(diag, [A, B], 0)
    assert _dm1(diag, [A, B, C], 2) == []                     # skipped: no second BAM
    assert diag.due(4)[0].data[0] == 1 and diag.due(8)[0].data[0] == 2 and not diag.busy
    assert _dm1(diag, [A, B, C], 80)[0].data[1] == 14         # the next 1 s DM1


def test_a_late_due_sends_one_packet_and_keeps_the_gap_to_the_next():
    diag = J1939Diag(DB, TICK_S)
    _dm1(diag, [A, B, C, D], 0)                               # 18 bytes: 3 packets
    assert diag.due(3) == []
    assert [f.data[0] for f in diag.due(20)] == [1]           # 16 ticks late: still one
    assert diag.due(23) == [] and [f.data[0] for f in diag.due(24)] == [2]


# -- the independent decoder ------------------------------------------------------------
def test_can_j1939_reassembles_the_bam_and_decodes_19_bit_spns_as_the_dbc_packs_them():
    diag = J1939Diag(DB, TICK_S)
    rx = Dm1Receiver()
    decoded = rx.feed(f for _, f in _bam_to_the_end(diag, _dm1(diag, [A, B, C, D], 0), 0))
    assert rx.delivered == [(0xFECA, bytes(LAMP_BYTES + sum((BYTES[d.name] for d in
                                                            (A, B, C, D)), [])))]
    (pgn, sa, lamps, dtcs), = decoded
    assert (pgn, sa) == (0xFECA, 0xF9)
    assert dtcs == [(520192, 31, 1), (639, 12, 126), (524287, 0, 5), (628, 2, 1)]
    assert lamps == {"pl": j1939.DtcLamp.OFF, "awl": j1939.DtcLamp.ON, "rsl": j1939.DtcLamp.OFF,
                     "mil": j1939.DtcLamp.OFF}


def test_can_j1939_decodes_the_ecus_single_dm1_frame():
    for d, expected in ((A, [(520192, 31, 1)]), (C, [(524287, 0, 5)]), (None, [(0, 0, 0)])):
        frame = can.Message(arbitration_id=DM1.frame_id, is_extended_id=True, data=_single_dm1(d))
        assert Dm1Receiver().feed([frame])[0][3] == expected


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 0x7FFFF), st.integers(0, 31), st.integers(0, 300)),
                max_size=20))
def test_any_dtc_list_round_trips_through_the_dm1_and_can_j1939(raw):
    dtcs = [_dtc(spn, fmi, occ, f"d{k}") for k, (spn, fmi, occ) in enumerate(raw)]
    diag = J1939Diag(DB, TICK_S)
    first = _dm1(diag, dtcs, 0)
    if first is None:
        frames = [can.Message(arbitration_id=DM1.frame_id, is_extended_id=True,
                              data=_single_dm1(dtcs[0] if dtcs else None))]
    else:
        frames = [f for _, f in _bam_to_the_end(diag, first, 0)]
    (pgn, _, _, decoded), = Dm1Receiver().feed(frames)
    assert pgn == 0xFECA
    assert decoded == ([(spn, fmi, min(max(occ, 1), 126)) for spn, fmi, occ in raw]
                       or [(0, 0, 0)])                        # J1939-73's "no DTC"


# -- requests ----------------------------------------------------------------------------
def test_dm2_of_one_previously_active_dtc_is_one_frame_with_bytes_7_8_reserved():
    diag = J1939Diag(DB, TICK_S)
    for dest in (0xF9, 0xFF):
        (frame,) = diag.on_request(_request(0xFECB, dest), 5, Memory(previous=[C]), LAMPS)
        assert frame.arbitration_id == 0x18FECBF9 and frame.timestamp == 5 * TICK_S
        assert list(frame.data) == LAMP_BYTES + BYTES[C.name] + [0xFF, 0xFF]
        assert Dm1Receiver().feed([frame])[0][::3] == (0xFECB, [(524287, 0, 5)])
    (frame,) = diag.on_request(_request(0xFECB), 5, Memory(), LAMPS)
    assert list(frame.data) == LAMP_BYTES + [0, 0, 0, 0, 0xFF, 0xFF]    # no DTC


def test_dm2_of_several_dtcs_is_a_bam_with_dm2s_pgn():
    diag = J1939Diag(DB, TICK_S)
    first = diag.on_request(_request(0xFECB), 40, Memory(previous=[D, A]), LAMPS)
    sent = _bam_to_the_end(diag, first, 40)
    assert list(sent[0][1].data) == [32, 10, 0, 2, 0xFF, 0xCB, 0xFE, 0x00]
    assert [t for t, _ in sent] == [40, 44, 48]
    (pgn, sa, _, dtcs), = Dm1Receiver().feed(f for _, f in sent)
    assert (pgn, sa, dtcs) == (0xFECB, 0xF9, [(628, 2, 1), (520192, 31, 1)])


def test_dm2_bam_requested_while_a_bam_is_under_way_cannot_respond_or_stays_silent():
    diag = J1939Diag(DB, TICK_S)
    _dm1(diag, [A, B], 0)
    memory = Memory(previous=[C, D])
    (ack,) = diag.on_request(_request(0xFECB), 1, memory, LAMPS)
    assert ack.arbitration_id == ACK_ID
    assert list(ack.data) == [3, 0xFF, 0xFF, 0xFF, TESTER, 0xCB, 0xFE, 0x00]
    assert diag.on_request(_request(0xFECB, 0xFF), 1, memory, LAMPS) == []
    assert [f.data[0] for f in diag.due(4)] == [1]            # DM1's BAM goes on
    single = diag.on_request(_request(0xFECB), 5, Memory(previous=[C]), LAMPS)
    assert [f.arbitration_id for f in single] == [0x18FECBF9]  # one frame needs no BAM


def test_dm11_clears_the_active_dtcs_and_acks_a_request_to_this_ecu():
    diag = J1939Diag(DB, TICK_S)
    memory = Memory(active=[A, B])
    (ack,) = diag.on_request(_request(0xFED3), 9, memory, LAMPS)
    assert memory.clears == 1 and memory.active() == []
    assert ack.arbitration_id == ACK_ID and ack.timestamp == 9 * TICK_S
    assert list(ack.data) == [0, 0xFF, 0xFF, 0xFF, TESTER, 0xD3, 0xFE, 0x00]
    assert diag.on_request(_request(0xFED3, 0xFF), 10, memory, LAMPS) == []
    assert memory.clears == 2                                 # a global DM11 clears too


def test_an_unsupported_pgn_is_nacked_to_this_ecu_and_ignored_globally():
    diag = J1939Diag(DB, TICK_S)
    memory = Memory(active=[A])
    (nack,) = diag.on_request(_request(0xFEDA), 0, memory, LAMPS)   # software id: not served
    assert nack.arbitration_id == ACK_ID
    assert list(nack.data) == [1, 0xFF, 0xFF, 0xFF, TESTER, 0xDA, 0xFE, 0x00]
    assert diag.on_request(_request(0xFEDA, 0xFF), 0, memory, LAMPS) == []
    assert memory.clears == 0


def test_requests_to_other_ecus_and_malformed_ones_are_ignored_malformed_counted():
    diag = J1939Diag(DB, TICK_S)
    memory = Memory(active=[A])
    to_engine = _request(0xFED3, dest=0x00)
    assert not diag.is_request(to_engine) and diag.on_request(to_engine, 0, memory, LAMPS) == []
    for dest in (0xF9, 0xFF):
        for dlc in (0, 2):
            short = _request(0xFED3, dest, dlc)
            assert diag.is_request(short) and diag.on_request(short, 0, memory, LAMPS) == []
    assert diag.malformed == 4 and memory.clears == 0
    dm1 = can.Message(arbitration_id=DM1.frame_id, is_extended_id=True, data=_single_dm1(A))
    assert not diag.is_request(dm1)


def test_a_dm1_without_j1939_73s_lamp_and_dtc_bytes_is_refused_by_name():
    text = DEFAULT_DBC.read_text()
    for old, new in ((" flash_lamps : 8|8", " flash_lamps : 40|8"),
                     (" occurrence_count : 40|7", " occurrence_count : 8|7"),
                     (" spn_conversion : 47|1", " spn_conversion : 15|1")):
        assert old in text
        text = text.replace(old, new)
    with pytest.raises(DbcError, match="DM1"):
        J1939Diag(cantools.database.load_string(text, strict=True), TICK_S)


def test_a_tick_that_went_back_does_not_stall_the_bam():
    """A restarted plant counts from tick 0 again: the BAM under way goes on at once
    rather than waiting for the old tick to come round."""
    j = J1939Diag(DB, TICK_S)
    dtcs = [_dtc(520192 + k, 2, 1) for k in range(3)]
    assert j.dm1(dtcs, LAMPS, 48000, lambda name: OCCURRENCES[name])
    assert j.due(48001) == [] and j.due(10) != [] and j.busy


def _request_to_ecu(pgn: int) -> can.Message:
    return can.Message(arbitration_id=0x18EAF9F1, is_extended_id=True, data=pgn.to_bytes(3, "little"))


def test_the_ecu_sends_dm1_by_bam_with_two_active_dtcs_and_counts_every_frame():
    from buslib import new_ecu, plant_frames
    ecu = new_ecu(1)
    frames = plant_frames({"cycle": "ftp75", "seed": 1, "duration_s": 4.0})
    n = len(messages_from(DB, PLANT))                # the plant's frames of a tick
    sent = ecu.on_frames(frames[:10 * n])
    for name in ("f_pe", "f_em_R"):                 # two active DTCs, held by DTC setting off
        ecu.dem.report(name, True, ecu.last_tick, ecu._snapshot)
    ecu.dem.setting_enabled = False
    for k in range(10 * n, len(frames), n):
        sent += ecu.on_frames(frames[k:k + n])
    ids = [f.arbitration_id for f in sent]
    assert ids.count(CM_ID) >= 2 and ids.count(DT_ID) == 2 * ids.count(CM_ID)   # 10 bytes: 2 packets
    assert DM1.frame_id not in ids[ids.index(CM_ID):]             # no single DM1 frame then
    assert ecu.frames_sent == len(sent)


def test_requests_in_a_burst_are_answered_in_their_place_among_the_ticks():
    from buslib import new_ecu, plant_frames
    frames = plant_frames({"cycle": "ftp75", "seed": 1, "duration_s": 1.0})[:120]
    burst = frames[:33] + [_request_to_ecu(0xFECB)] + frames[33:70] + [_request_to_ecu(0xFECA)] + frames[70:]
    one_by_one, at_once = new_ecu(1), new_ecu(1)
    expected = [f for msg in burst for f in one_by_one.on_frame(msg)]
    got = at_once.on_frames(burst)
    assert [(f.arbitration_id, bytes(f.data)) for f in got] == \
        [(f.arbitration_id, bytes(f.data)) for f in expected]
    assert sum(f.arbitration_id == 0x18FECBF9 for f in got) == 1     # DM2, after tick 5
