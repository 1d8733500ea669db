"""UDS (ecu_diag.uds over ecu_diag.uds_transport): the server alone, byte for byte against
responses worked out from ISO 14229-1 (positive responses, each NRC, sessions and S3,
seed and key, suppressed and functional responses, clearing with the NVM, a threshold
write reaching the diagnosis, a hard reset's operation cycle); then udsoncan's client
over can-isotp on python-can's virtual bus, ISO-TP flow control included."""

from __future__ import annotations

import contextlib
import copy
import functools
import struct
import threading
import uuid

import can
import isotp
import pytest
import udsoncan
from hypothesis import given, settings
from hypothesis import strategies as st
from udsoncan.client import Client
from udsoncan.connections import PythonIsoTpConnection
from udsoncan.exceptions import NegativeResponseException

from buslib import DB, plant_frames
from ecu_diag.calibration import load_calibration
from ecu_diag.core.binding import CoreNotBuilt
from ecu_diag.core.library import ecu as core_ecu
from ecu_diag.dem import NOT_COMPLETED_THIS_CYCLE, PENDING, TEST_FAILED, TF_THIS_CYCLE
from ecu_diag.ecu import Ecu
from ecu_diag.nvm import Nvm
from ecu_diag.uds import UdsServer
from ecu_diag.uds_transport import UdsTransport
from truckbus import diag

CAL = load_calibration()
# f_pe debounced over 4 failed reports: one report leaves its FDC at ceil(127 / 4) = 32
CAL_PREFAILED = copy.deepcopy(CAL)
CAL_PREFAILED["dtc"]["f_pe"]["debounce_failed_ticks"] = 4

SEED = bytes.fromhex("11 12 13 14")
h = bytes.fromhex


def _key(seed: bytes) -> bytes:
    """The seed/key rule as docs/uds.md states it."""
    x = int.from_bytes(seed, "big")
    return (((x * 0x41C64E6D + 0x3039) ^ 0xA5A5A5A5) & 0xFFFFFFFF).to_bytes(4, "big")


KEY = _key(SEED)
BAD_KEY = bytes(b ^ 0xFF for b in KEY)

# freeze frames by tick, every field of truckbus.diag.SNAPSHOT, values exact in float32
FREEZE = {
    100: {"vehicle_speed": 52.5, "gear": 4, "SoC_est": 0.625, "U_batt": 650.25,
          "I_batt": -120.5, "w_gb": 210.0, "T_em": 350.75, "tick": 100, "time": 1.25},
    180: {"vehicle_speed": 48.0, "gear": 3, "SoC_est": 0.5, "U_batt": 640.5,
          "I_batt": 80.25, "w_gb": 180.5, "T_em": -40.0, "tick": 180, "time": 2.25},
    300: {"vehicle_speed": 0.0, "gear": 0, "SoC_est": 0.75, "U_batt": 700.0,
          "I_batt": -1.5, "w_gb": 0.0, "T_em": 0.0, "tick": 300, "time": 3.75},
}
SNAPSHOT_FIELDS = [f.name for f in diag.SNAPSHOT.fields]


def _freeze_bytes(tick: int) -> bytes:
    """DID 0xDF00 by hand: speed f32, gear u8, SoC, U, I, w_gb, T_em f32, tick u32, time f32."""
    s = FREEZE[tick]
    return struct.pack(">fBfffffIf", s["vehicle_speed"], s["gear"], s["SoC_est"], s["U_batt"],
                       s["I_batt"], s["w_gb"], s["T_em"], s["tick"], s["time"])


def _memory(ecu: Ecu) -> None:
    """f_em_R failing from tick 100, confirmed at 180 (records 0x01 and 0x02): status 0xAF;
    f_batt_sc failed at 300 and passed at 301 (record 0x01): 0x26, FDC -128; f_pe one
    failed report, prefailed: 0x50, FDC 32 (on CAL_PREFAILED); the others untested: 0x50."""
    dem = ecu.dem
    for tick in range(100, 181):
        dem.report("f_em_R", True, tick, functools.partial(FREEZE.__getitem__, tick))
    dem.report("f_batt_sc", True, 300, functools.partial(FREEZE.__getitem__, 300))
    dem.report("f_batt_sc", False, 301)
    dem.report("f_pe", True, 302)


# every DTC in UDS number order, with its status in _memory's state
SUPPORTED = ("062F00 50 1A0100 50 1A0200 AF 1A0300 50 1A0400 26 1A1000 50 1A1100 50 "
             "1A1200 50 1A1300 50 1A1400 50 1A1500 50 1A1600 50 C10000 50")


def _ecu(**kw) -> Ecu:
    return Ecu(DB, CAL_PREFAILED, 1, **kw)


class Probe:
    """Requests to a UdsServer at a time the test sets; each returns what was sent."""

    def __init__(self, ecu: Ecu):
        self.ecu = ecu
        self.server = UdsServer(ecu, seed_source=lambda n: SEED[:n])
        self.now = 0.0

    def ask(self, request: str | bytes, functional: bool = False) -> list[bytes]:
        out: list[bytes] = []
        data = h(request) if isinstance(request, str) else request
        self.server.handle(data, functional, self.now, out.append)
        return out

    def unlock(self) -> None:
        assert self.ask("10 03") == [h("50 03 00 32 01 F4")]
        assert self.ask("27 01") == [h("67 01") + SEED]
        assert self.ask(h("27 02") + KEY) == [h("67 02")]


def _nrc(sid: int, code: int) -> list[bytes]:
    return [bytes((0x7F, sid, code))]


@pytest.fixture(scope="module")
def quiet_frames() -> list:
    return plant_frames({"cycle": "ftp75", "seed": 3, "duration_s": 5.0})


# -- the server alone --------------------------------------------------------------
def test_sessions_and_tester_present_answer_as_iso_14229_says():
    t = Probe(_ecu())
    # P2server_max 50 ms in 1 ms steps, P2*server_max 5000 ms in 10 ms steps
    assert t.ask("10 01") == [h("50 01 00 32 01 F4")]
    assert t.ask("22 F1 86") == [h("62 F1 86 01")]
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert t.ask("22 F1 86") == [h("62 F1 86 03")]
    assert t.ask("3E 00") == [h("7E 00")]
    assert t.ask("10 01") == [h("50 01 00 32 01 F4")]
    assert t.ask("22 F1 86") == [h("62 F1 86 01")]


def test_the_data_identifiers_read_byte_for_byte(quiet_frames):
    ecu = _ecu()
    for f in quiet_frames:
        ecu.on_frame(f)
    t = Probe(ecu)
    version = ecu.software_version.encode().ljust(16, b"\0")
    assert t.ask("22 F1 95") == [h("62 F1 95") + version]
    assert t.ask("22 F1 82") == [h("62 F1 82") + ecu.calibration_id.to_bytes(4, "big")]
    assert t.ask("22 FD 00") == [h("62 FD 00 01")]
    assert t.ask("22 FD 01") == [h("62 FD 01") + ecu.outputs.candidates.to_bytes(2, "big")]
    assert t.ask("22 FD 02") == [h("62 FD 02") + bytes(12)]      # a clean run: no bad frame
    x = ecu.outputs.tests[0]
    assert x.valid
    assert t.ask("22 FD 10") == [h("62 FD 10 01") + struct.pack(">fff", x.r, x.T, x.T_over_J)]
    assert t.ask("22 FD 20") == [h("62 FD 20") + struct.pack(">f", ecu.thresholds()[0])]
    # several in one request, in the order asked; an unknown one among them left out
    assert t.ask("22 FD 00 F1 86") == [h("62 FD 00 01 F1 86 01")]
    assert t.ask("22 12 34 FD 00") == [h("62 FD 00 01")]
    # System 1 has 4 tests: no fifth test, nor its threshold; the freeze frame only in 0x19
    assert ecu.n_tests == 4
    for did in ("FD 14", "FD 24", "DF 00", "12 34"):
        assert t.ask("22 " + did) == _nrc(0x22, 0x31)


def test_the_dtc_information_reads_byte_for_byte():
    ecu = _ecu()
    _memory(ecu)
    t = Probe(ecu)
    # 0x01 number by mask: availability 0xFF, format 0x01 (ISO 14229-1), count
    assert t.ask("19 01 04") == [h("59 01 FF 01 00 02")]             # pending: two
    assert t.ask("19 01 08") == [h("59 01 FF 01 00 01")]
    assert t.ask("19 01 00") == [h("59 01 FF 01 00 00")]
    # 0x02 DTCs by mask, 0x0A every supported DTC
    assert t.ask("19 02 08") == [h("59 02 FF 1A 02 00 AF")]
    assert t.ask("19 02 24") == [h("59 02 FF 1A 02 00 AF 1A 04 00 26")]
    assert t.ask("19 0A") == [h("59 0A FF " + SUPPORTED)]
    # 0x03 snapshot identification: DTC and record number for each record held
    assert t.ask("19 03") == [h("59 03 1A 02 00 01 1A 02 00 02 1A 04 00 01")]
    # 0x04 snapshot records: record, 1 identifier, DID 0xDF00, its data
    first = h("01 01 DF 00") + _freeze_bytes(100)
    confirmation = h("02 01 DF 00") + _freeze_bytes(180)
    assert t.ask("19 04 1A 02 00 FF") == [h("59 04 1A 02 00 AF") + first + confirmation]
    assert t.ask("19 04 1A 02 00 01") == [h("59 04 1A 02 00 AF") + first]
    assert t.ask("19 04 1A 02 00 02") == [h("59 04 1A 02 00 AF") + confirmation]
    assert t.ask("19 04 1A 04 00 02") == [h("59 04 1A 04 00 26")]      # not taken: none
    assert t.ask("19 04 1A 01 00 FF") == [h("59 04 1A 01 00 50")]      # no entry
    # 0x06 extended data: occurrence 1, aging 0, aged 0, FDC (signed)
    assert t.ask("19 06 1A 02 00 FF") == [h("59 06 1A 02 00 AF 01 01 02 00 03 00 04 7F")]
    assert t.ask("19 06 1A 04 00 FF") == [h("59 06 1A 04 00 26 01 01 02 00 03 00 04 80")]
    assert t.ask("19 06 1A 03 00 04") == [h("59 06 1A 03 00 50 04 20")]
    # 0x14 fault detection counters of the prefailed DTCs only (0 < FDC < 127)
    assert t.ask("19 14") == [h("59 14 1A 03 00 20")]
    # an unknown DTC, an unknown record
    assert t.ask("19 04 12 34 56 FF") == _nrc(0x19, 0x31)
    assert t.ask("19 04 1A 02 00 03") == _nrc(0x19, 0x31)
    assert t.ask("19 06 12 34 56 FF") == _nrc(0x19, 0x31)
    assert t.ask("19 06 1A 02 00 05") == _nrc(0x19, 0x31)


@pytest.mark.parametrize("request_, extended", [
    ("10", False), ("10 03 00", False),
    ("3E", False), ("3E 00 00", False),
    ("11", False), ("11 01 00", False),
    ("22", False), ("22 F1", False), ("22 F1 86 00", False), ("22" + " FD 00" * 9, False),
    ("2E", True), ("2E FD", True), ("2E FD 20", True), ("2E FD 20 3F 00 00", True),
    ("2E FD 20 3F 00 00 00 00", True),
    ("19", False), ("19 02", False), ("19 02 FF 00", False), ("19 0A 00", False),
    ("19 04 1A 02 00", False), ("19 06 1A 02 00 FF 00", False), ("19 14 00", False),
    ("14", False), ("14 FF FF", False),
    ("85", True), ("85 02 00", True), ("85 02 FF FF", True),
    ("27", True), ("27 01 00", True), ("27 02", True), ("27 02 00 00 00", True),
])
def test_each_service_refuses_a_wrong_length_with_0x13(request_, extended):
    t = Probe(_ecu())
    if extended:
        t.unlock()
    sid = h(request_)[0]
    assert t.ask(request_) == _nrc(sid, 0x13)


def test_unknown_services_and_sub_functions_are_0x11_and_0x12():
    t = Probe(_ecu())
    for request in ("31 01 FF 00", "2F FD 00 03", "23 11 00 00", "34", "BA"):
        assert t.ask(request) == _nrc(h(request)[0], 0x11)
    # programming session, keyOffOnReset, a sub-function of 0x19 this ECU lacks; the
    # sub-function is checked before the whole length
    for request in ("10 02", "10 04 00", "3E 01", "3E 02 00", "11 02", "11 04", "19 42 FF",
                    "19 FF"):
        assert t.ask(request) == _nrc(h(request)[0], 0x12)
    t.unlock()
    for request in ("85 03", "85 00", "27 03", "27 04 00"):
        assert t.ask(request) == _nrc(h(request)[0], 0x12)


def test_the_extended_session_services_are_0x7f_in_the_default_session():
    t = Probe(_ecu())
    assert t.ask("27 01") == _nrc(0x27, 0x7F)
    assert t.ask("2E FD 20 3F 00 00 00") == _nrc(0x2E, 0x7F)
    assert t.ask("85 02") == _nrc(0x85, 0x7F)


def test_a_threshold_outside_its_plausible_range_is_0x31_and_a_hard_reset_restores_it():
    """A tenth to ten times the calibrated J (test 1: 4.84); 1.4e-45, 1e-38, 1e30 and 3.4e38
    are refused (before: accepted, alarming every tick or switching the test off), and
    a written J lasts until the next hard reset."""
    ecu = _ecu()
    J = ecu.thresholds()[0]
    t = Probe(ecu)
    t.unlock()
    for value in (1.4e-45, 1e-38, 1e30, 3.4e38, J * 0.099, J * 10.01):
        assert t.ask("2E FD 20 " + struct.pack(">f", value).hex(" ")) == _nrc(0x2E, 0x31), value
    assert ecu.thresholds()[0] == J
    assert ecu.threshold_range(0) == pytest.approx((J / 10, J * 10))
    assert t.ask("2E FD 20 " + struct.pack(">f", 2.0).hex(" ")) == [h("6E FD 20")]
    assert ecu.thresholds()[0] == 2.0
    assert t.ask("11 01") == [h("51 01")]
    assert ecu.thresholds()[0] == J


@pytest.mark.parametrize("core", ["python", "c"])
def test_a_threshold_write_needs_security_and_the_diagnosis_then_uses_it(core, quiet_frames):
    try:
        ecus = [core_ecu(DB, CAL, 1, core) for _ in range(2)]
    except CoreNotBuilt as exc:
        pytest.skip(str(exc))
    kept, written = ecus
    J = kept.thresholds()[0]
    t = Probe(written)
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert t.ask("2E FD 20 3F 00 00 00") == _nrc(0x2E, 0x33)           # locked
    t.unlock()
    for value in ("00 00 00 00", "BF 80 00 00", "7F C0 00 00", "7F 80 00 00"):   # 0, -1, NaN, inf
        assert t.ask("2E FD 20 " + value) == _nrc(0x2E, 0x31)
    for request in ("2E FD 24 3F 00 00 00", "2E F1 86 03", "2E 12 34 00"):
        assert t.ask(request) == _nrc(0x2E, 0x31)                     # absent or read-only
    assert written.thresholds()[0] == J
    assert t.ask("2E FD 20 3F 00 00 00") == [h("6E FD 20")]            # J = 0.5
    assert written.thresholds() == [0.5, *kept.thresholds()[1:]]
    assert t.ask("22 FD 20") == [h("62 FD 20 3F 00 00 00")]
    seen: dict[str, list] = {"kept": [], "written": []}
    for name, ecu in zip(seen, ecus):
        ecu.tick_listeners.append(lambda tick, o, got=seen[name]: got.append(
            (o.alarmed & 1, o.tests[0].T, o.tests[0].T_over_J)))
        for f in quiet_frames:
            ecu.on_frame(f)
    # the same frames, the same T; only the written ECU's test 1 alarms (its T passes 0.5)
    assert [T for _, T, _ in seen["kept"]] == [T for _, T, _ in seen["written"]]
    assert J > max(T for _, T, _ in seen["kept"]) > 0.5
    assert not any(a for a, _, _ in seen["kept"]) and any(a for a, _, _ in seen["written"])
    for _, T, T_over_J in seen["written"]:
        assert T_over_J == pytest.approx(T / 0.5, rel=1e-12)
    # the alarm (latched) comes on the first tick whose T passes the new J
    first_alarm = next(i for i, (a, _, _) in enumerate(seen["written"]) if a)
    assert first_alarm == next(i for i, (_, T, _) in enumerate(seen["written"]) if T > 0.5)


def test_seed_and_key_with_three_attempts_and_the_delay():
    t = Probe(_ecu())
    assert _key(SEED) == diag.security_key(SEED)
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert t.ask(h("27 02") + KEY) == _nrc(0x27, 0x24)               # no seed asked for
    for attempt in (1, 2, 3):
        t.now += 0.1
        assert t.ask("27 01") == [h("67 01") + SEED]
        assert t.ask(h("27 02") + BAD_KEY) == _nrc(0x27, 0x35 if attempt < 3 else 0x36)
    failed_at = t.now
    for dt in (0.1, 4.0, 8.0, 9.9):                 # tester present keeps the session up
        t.now = failed_at + dt
        assert t.ask("27 01") == _nrc(0x27, 0x37)
        assert t.ask("3E 00") == [h("7E 00")]
    t.now = failed_at + 10.0
    assert t.ask("27 01") == [h("67 01") + SEED]
    assert t.ask(h("27 02") + KEY) == [h("67 02")]
    assert t.server.unlocked
    assert t.ask("27 01") == [h("67 01 00 00 00 00")]                # unlocked: zero seed
    # any change of session locks again
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert t.ask("2E FD 20 3F 00 00 00") == _nrc(0x2E, 0x33)


NO_FAILED_KEYS = {"failed_keys": 0, "delay": False}


def test_a_reset_or_a_restart_clears_neither_the_wrong_keys_nor_their_delay(tmp_path):
    """Before: after two wrong keys an 11 03 let a tester try again (16 wrong keys, no 0x36),
    and a restart cleared the count."""
    path = tmp_path / "dtc.nvm"
    ecu = Ecu(DB, CAL_PREFAILED, 1, nvm=Nvm(path))
    t = Probe(ecu)
    answers = []
    for _ in range(3):
        assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
        assert t.ask("27 01") == [h("67 01") + SEED]
        answers += t.ask(h("27 02") + BAD_KEY)
        assert t.ask("11 03") == [h("51 03")]                        # a soft reset between
    assert answers == _nrc(0x27, 0x35) * 2 + _nrc(0x27, 0x36)
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert t.ask("27 01") == _nrc(0x27, 0x37)                         # the delay runs
    # two more wrong keys after the delay, then a restart: the count is the stored one
    t.now += diag.SECURITY_DELAY_S
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    for _ in range(2):
        assert t.ask("27 01") == [h("67 01") + SEED]
        assert t.ask(h("27 02") + BAD_KEY) == _nrc(0x27, 0x35)
    restarted = Probe(Ecu(DB, CAL_PREFAILED, 1, nvm=Nvm(path)))
    assert restarted.ecu.security == {"failed_keys": 2, "delay": False}
    assert restarted.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert restarted.ask("27 01") == [h("67 01") + SEED]
    assert restarted.ask(h("27 02") + BAD_KEY) == _nrc(0x27, 0x36)   # the third, not the first
    # a restart while the delay runs starts it again
    again = Probe(Ecu(DB, CAL_PREFAILED, 1, nvm=Nvm(path)))
    assert again.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert again.ask("27 01") == _nrc(0x27, 0x37)
    again.now += diag.SECURITY_DELAY_S
    assert again.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert again.ask("27 01") == [h("67 01") + SEED]
    assert again.ask(h("27 02") + KEY) == [h("67 02")]
    assert Ecu(DB, CAL_PREFAILED, 1, nvm=Nvm(path)).security == NO_FAILED_KEYS


def test_s3_timeout_returns_to_default_locked_with_dtc_setting_on():
    ecu = _ecu()
    t = Probe(ecu)
    t.unlock()
    assert t.ask("85 02") == [h("C5 02")]
    t.now = 4.9
    assert t.ask("3E 00") == [h("7E 00")]
    t.server.poll(4.9 + diag.S3_S - 0.01)
    assert t.server.session == diag.EXTENDED_SESSION and t.server.unlocked
    t.server.poll(4.9 + diag.S3_S + 0.01)
    assert t.server.session == diag.DEFAULT_SESSION and not t.server.unlocked
    assert ecu.dem.setting_enabled
    t.now = 10.0
    assert t.ask("22 F1 86") == [h("62 F1 86 01")]
    assert t.ask("2E FD 20 3F 00 00 00") == _nrc(0x2E, 0x7F)
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert t.ask("2E FD 20 3F 00 00 00") == _nrc(0x2E, 0x33)
    # a request itself, late, finds the session gone before it is served
    t.now = 20.0
    assert t.ask("22 F1 86") == [h("62 F1 86 01")]


def test_suppress_pos_rsp_msg_indication_bit_quiets_only_positive_responses():
    ecu = _ecu()
    t = Probe(ecu)
    assert t.ask("3E 80") == []
    assert t.ask("10 83") == [] and t.server.session == diag.EXTENDED_SESSION
    assert t.ask("85 82") == [] and not ecu.dem.setting_enabled
    assert t.ask("85 81") == [] and ecu.dem.setting_enabled
    assert t.ask("3E 81") == _nrc(0x3E, 0x12)                         # negative: sent
    assert t.ask("10 82") == _nrc(0x10, 0x12)
    assert t.ask("11 81") == [] and t.server.session == diag.DEFAULT_SESSION


def test_functional_requests_keep_quiet_about_0x11_0x12_0x31_and_0x7f():
    t = Probe(_ecu())
    for request in ("31 01 FF 00", "10 02", "3E 01", "22 12 34", "19 04 12 34 56 FF",
                    "14 12 34 56", "27 01", "85 02", "2E FD 20 3F 00 00 00"):
        assert t.ask(request, functional=True) == [], request
        assert t.ask(request) != []                                   # physically: an NRC
    assert t.ask("10", functional=True) == _nrc(0x10, 0x13)           # not one of them
    assert t.ask("3E 00", functional=True) == [h("7E 00")]
    assert t.ask("3E 80", functional=True) == []
    assert t.ask("22 F1 86", functional=True) == [h("62 F1 86 01")]
    t.unlock()
    assert t.ask("2E FD 20 3F 00 00", functional=True) == _nrc(0x2E, 0x13)


def test_control_dtc_setting_freezes_the_memory():
    ecu = _ecu()
    t = Probe(ecu)
    t.unlock()
    assert t.ask("85 02") == [h("C5 02")]
    assert not ecu.dem.report("f_em_R", True, 10)
    assert t.ask("19 02 2F") == [h("59 02 FF")]
    assert t.ask("85 01 FF FF FF") == [h("C5 01")]                     # groupOfDTC: all
    assert t.ask("85 02 1A 02 00") == _nrc(0x85, 0x31)                 # one group: not supported
    assert ecu.dem.report("f_em_R", True, 11)
    assert t.ask("19 02 01") == [h("59 02 FF 1A 02 00 27")]


def test_clear_with_an_nvm_answers_0x78_first_and_empties_the_memory_on_disk(tmp_path):
    path = tmp_path / "dtc.nvm"
    ecu = _ecu(nvm=Nvm(path))
    _memory(ecu)
    assert ecu.store_now()
    on_disk = Nvm(path).load().payload
    assert [e["dtc"] for e in on_disk["entries"]] == ["f_em_R", "f_batt_sc"]
    t = Probe(ecu)
    assert t.ask("14 12 34 56") == _nrc(0x14, 0x31)                    # no such DTC: no 0x78
    assert t.ask("14 1A 02 00") == [h("7F 14 78"), h("54")]            # one DTC
    assert [e["dtc"] for e in Nvm(path).load().payload["entries"]] == ["f_batt_sc"]
    assert t.ask("19 0A") == [h("59 0A FF " + SUPPORTED.replace("1A0200 AF", "1A0200 50"))]
    assert t.ask("14 FF FF FF") == [h("7F 14 78"), h("54")]            # all
    assert Nvm(path).load().payload == {"dtcs": {}, "entries": [], "security": NO_FAILED_KEYS}
    assert t.ask("19 0A") == [h("59 0A FF " + SUPPORTED.replace("AF", "50").replace("26", "50"))]
    assert t.ask("19 03") == [h("59 03")]
    # the next run from that memory starts empty
    assert Ecu(DB, CAL, 1, nvm=Nvm(path)).dem.entries == {}


def test_clear_without_an_nvm_answers_at_once_and_a_failed_write_is_0x72(tmp_path):
    t = Probe(_ecu())
    assert t.ask("14 FF FF FF") == [h("54")]
    path = tmp_path / "dtc.nvm"
    ecu = _ecu(nvm=Nvm(path))
    _memory(ecu)
    path.mkdir()                                 # a folder where the copy should go
    assert Probe(ecu).ask("14 FF FF FF") == [h("7F 14 78"), h("7F 14 72")]


def test_a_hard_reset_begins_an_operation_cycle_and_a_soft_reset_does_not():
    ecu = _ecu()
    _memory(ecu)
    t = Probe(ecu)
    t.unlock()
    assert t.ask("11 03") == [h("51 03")]
    assert t.server.session == diag.DEFAULT_SESSION and not t.server.unlocked
    assert t.ask("19 0A") == [h("59 0A FF " + SUPPORTED)]              # the same cycle
    t.unlock()
    assert t.ask("11 01") == [h("51 01")]
    assert t.server.session == diag.DEFAULT_SESSION and not t.server.unlocked
    for name in ("f_em_R", "f_batt_sc"):
        status = ecu.dem.dtcs[name].status
        assert not status & TF_THIS_CYCLE and status & NOT_COMPLETED_THIS_CYCLE
        assert status & PENDING                  # failed in the cycle that ended
    assert not ecu.dem.dtcs["f_em_R"].status & TEST_FAILED
    # f_em_R 0xAF -> 0xEC, f_batt_sc 0x26 -> 0x64; the FDCs start again from 0
    assert t.ask("19 0A") == [h("59 0A FF " + SUPPORTED.replace("AF", "EC").replace("26", "64"))]
    assert t.ask("19 14") == [h("59 14")]
    # a cycle in which f_batt_sc was tested and passed: pendingDTC clears at the next one
    ecu.dem.report("f_batt_sc", False, 400)
    assert t.ask("19 02 01") == [h("59 02 FF")]
    assert t.ask("11 01") == [h("51 01")]
    assert t.ask("19 06 1A 04 00 01") == [h("59 06 1A 04 00 60 01 01")]


# -- udsoncan's client over can-isotp ------------------------------------------------
TESTER_ADDRESS = isotp.Address(isotp.AddressingMode.NormalFixed_29bits, source_address=0xF1,
                               target_address=0xF9)
# a block of 2 consecutive frames per flow control, so a long response needs several
TESTER_PARAMS = {"blocksize": 2, "stmin": 0, "tx_padding": 0xCC}


class EcuOnBus:
    """The ECU's UDS side on a virtual bus: UdsTransport and UdsServer pumped by a thread."""

    def __init__(self, ecu: Ecu, channel: str):
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.server = UdsServer(ecu, seed_source=lambda n: SEED[:n])
        self.transport = UdsTransport(self.server, self.bus.send)
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                frame = self.bus.recv(timeout=0.001)
                if frame is not None and self.transport.wants(frame):
                    self.transport.receive(frame)
                self.transport.process()
        except BaseException as exc:             # the test says so, not a silent thread
            self.error = exc

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.bus.shutdown()


@pytest.fixture
def channel() -> str:
    return f"uds-{uuid.uuid4().hex}"


def _client_config() -> dict:
    return {**udsoncan.configs.default_client_config,
            "data_identifiers": {did: udsoncan.DidCodec(spec.fmt) for did, spec in diag.DIDS.items()},
            "dtc_snapshot_did_size": 2, "extended_data_size": 1,
            "security_algo": lambda level, seed, params: diag.security_key(seed),
            # the ECU's P2 of 50 ms is read but not used: a loaded test machine is slower
            "use_server_timing": False, "p2_timeout": 2.0, "p2_star_timeout": 5.0,
            "request_timeout": 10.0}


@contextlib.contextmanager
def uds_client(ecu: Ecu, channel: str):
    """(client, the ECU's side, a sniffer bus seeing every frame) on ``channel``."""
    side = EcuOnBus(ecu, channel)
    tester = can.Bus(interface="virtual", channel=channel)
    sniffer = can.Bus(interface="virtual", channel=channel)
    try:
        stack = isotp.CanStack(tester, address=TESTER_ADDRESS, params=TESTER_PARAMS)
        with Client(PythonIsoTpConnection(stack), config=_client_config()) as client:
            yield client, side, sniffer
    finally:
        side.stop()
        tester.shutdown()
        sniffer.shutdown()
    assert side.error is None


def _frames(sniffer: can.BusABC) -> list[can.Message]:
    out = []
    while (msg := sniffer.recv(timeout=0.0)) is not None:
        out.append(msg)
    return out


def test_udsoncan_reads_the_identifiers_and_the_event_memory(channel):
    ecu = _ecu()
    _memory(ecu)
    with uds_client(ecu, channel) as (client, side, sniffer):
        r = client.change_session(3)
        assert r.service_data.session_echo == 3
        assert r.service_data.p2_server_max == 0.05 and r.service_data.p2_star_server_max == 5.0
        assert client.tester_present().positive
        values = client.read_data_by_identifier([0xFD00, 0xF195, 0xF186, 0xFD10]).service_data.values
        assert values[0xFD00] == (1,) and values[0xF186] == (3,)
        assert values[0xF195][0].rstrip(b"\0").decode() == ecu.software_version
        assert values[0xFD10] == (0, 0.0, 0.0, 0.0)                   # no tick diagnosed yet
        assert client.read_data_by_identifier([0xFD20]).service_data.values[0xFD20] == (
            pytest.approx(ecu.thresholds()[0], rel=1e-6),)

        r = client.get_number_of_dtc_by_status_mask(0x04)
        assert r.service_data.dtc_count == 2
        assert r.service_data.dtc_format == udsoncan.Dtc.Format.ISO14229_1
        assert r.service_data.status_availability.get_byte_as_int() == 0xFF
        dtcs = client.get_dtc_by_status_mask(0x08).service_data.dtcs
        assert [(d.id, d.status.get_byte_as_int()) for d in dtcs] == [(0x1A0200, 0xAF)]
        assert dtcs[0].status.confirmed and dtcs[0].status.warning_indicator_requested

        dtcs = client.get_dtc_snapshot_identification().service_data.dtcs
        assert [(d.id, d.snapshots) for d in dtcs] == [(0x1A0200, [1, 2]), (0x1A0400, [1])]
        dtc = client.get_dtc_snapshot_by_dtc_number(0x1A0200, 0xFF).service_data.dtcs[0]
        assert dtc.status.get_byte_as_int() == 0xAF
        assert [(s.record_number, s.did) for s in dtc.snapshots] == [(1, 0xDF00), (2, 0xDF00)]
        assert [dict(zip(SNAPSHOT_FIELDS, s.data)) for s in dtc.snapshots] == [FREEZE[100],
                                                                                 FREEZE[180]]
        dtc = client.get_dtc_extended_data_by_dtc_number(0x1A0400).service_data.dtcs[0]
        assert [(e.record_number, e.raw_data) for e in dtc.extended_data] == [
            (1, b"\x01"), (2, b"\x00"), (3, b"\x00"), (4, b"\x80")]
        dtcs = client.get_dtc_fault_counter().service_data.dtcs
        assert [(d.id, d.fault_counter) for d in dtcs] == [(0x1A0300, 32)]

        _frames(sniffer)
        dtcs = client.get_supported_dtc().service_data.dtcs      # multi-frame
        frames = _frames(sniffer)
    expected = SUPPORTED.split()
    assert [(f"{d.id:06X}", f"{d.status.get_byte_as_int():02X}") for d in dtcs] == list(
        zip(expected[::2], expected[1::2]))
    # ISO 15765-2: the FF carries 6 of the response's n bytes, each CF 7; the tester's FC
    # after the FF and every 2 CFs
    n = 3 + 4 * len(expected) // 2
    n_cf = -(-(n - 6) // 7)
    want = [(diag.PHYSICAL_REQUEST_ID, 0), (diag.RESPONSE_ID, 1)]
    for i in range(n_cf):
        want += [(diag.PHYSICAL_REQUEST_ID, 3)] * (i % 2 == 0) + [(diag.RESPONSE_ID, 2)]
    kinds = [(f.arbitration_id, f.data[0] >> 4) for f in frames]
    assert kinds == want
    assert frames[1].data[:2] == bytes((0x10, n))
    assert [f.data[0] & 0x0F for f in frames if f.data[0] >> 4 == 2] == [
        i % 16 for i in range(1, n_cf + 1)]
    assert all(len(f.data) == 8 for f in frames if f.arbitration_id == diag.RESPONSE_ID)


def test_udsoncan_unlocks_writes_clears_and_resets(channel, tmp_path):
    path = tmp_path / "dtc.nvm"
    ecu = _ecu(nvm=Nvm(path))
    _memory(ecu)
    assert ecu.store_now()
    with uds_client(ecu, channel) as (client, side, sniffer):
        client.change_session(3)
        with pytest.raises(NegativeResponseException) as refused:
            client.write_data_by_identifier(0xFD20, 0.5)
        assert refused.value.response.code == 0x33
        assert client.unlock_security_access(1).positive
        assert side.server.unlocked
        assert client.write_data_by_identifier(0xFD20, 0.5).service_data.did_echo == 0xFD20
        assert ecu.thresholds()[0] == 0.5
        assert client.read_data_by_identifier([0xFD20]).service_data.values[0xFD20] == (0.5,)

        assert client.control_dtc_setting(2).service_data.setting_type_echo == 2
        assert not ecu.dem.setting_enabled
        assert client.control_dtc_setting(1).service_data.setting_type_echo == 1
        assert ecu.dem.setting_enabled

        _frames(sniffer)
        assert client.clear_dtc(0xFFFFFF).positive               # through the 0x78
        sent = [bytes(f.data) for f in _frames(sniffer) if f.arbitration_id == diag.RESPONSE_ID]
        assert sent == [h("03 7F 14 78 CC CC CC CC"), h("01 54 CC CC CC CC CC CC")]
        assert Nvm(path).load().payload == {"dtcs": {}, "entries": [], "security": NO_FAILED_KEYS}
        assert client.get_number_of_dtc_by_status_mask(0xAF).service_data.dtc_count == 0

        assert client.ecu_reset(1).service_data.reset_type_echo == 1
        assert side.server.session == diag.DEFAULT_SESSION and not side.server.unlocked
        assert client.read_data_by_identifier([0xF186]).service_data.values[0xF186] == (1,)
        with pytest.raises(NegativeResponseException) as refused:
            client.control_dtc_setting(2)
        assert refused.value.response.code == 0x7F


@pytest.mark.slow
def test_the_transport_answers_functional_single_frames_and_ignores_the_rest(channel):
    ecu = _ecu()
    side = EcuOnBus(ecu, channel)
    tester = can.Bus(interface="virtual", channel=channel)

    def ask(data: str, functional: bool = True) -> list[bytes]:
        frame_id = diag.FUNCTIONAL_REQUEST_ID if functional else diag.PHYSICAL_REQUEST_ID
        tester.send(can.Message(arbitration_id=frame_id, is_extended_id=True,
                                data=h(data).ljust(8, b"\xCC")))
        got, wait = [], 0.25                     # for the first frame; then for any behind it
        while (msg := tester.recv(timeout=wait)) is not None:
            assert msg.arbitration_id == diag.RESPONSE_ID and msg.is_extended_id
            got.append(bytes(msg.data))
            wait = 0.05
        return got

    try:
        assert ask("02 3E 00") == [h("02 7E 00 CC CC CC CC CC")]
        assert ask("03 22 F1 86") == [h("04 62 F1 86 01 CC CC CC")]
        assert ask("02 10 02") == []                              # 0x12, functional: quiet
        assert ask("02 10 02", functional=False) == [h("03 7F 10 12 CC CC CC CC")]
        assert ask("10 09 22 F1 86 FD 00 FD") == []               # a first frame: ignored
        assert side.transport.ignored == 1
        assert ask("02 3E 80") == []
    finally:
        side.stop()
        tester.shutdown()
    assert side.error is None


# -- what must not bring the server down -------------------------------------------
def test_a_value_beyond_float32_is_sent_as_infinity(quiet_frames):
    ecu = _ecu()
    t = Probe(ecu)
    ecu.set_threshold(0, 2.0 ** -149)     # below what a tester may write (0x2E), set directly
    answers = []
    ecu.tick_listeners.append(lambda tick, o: answers.append((o.tests[0].T, t.ask("22 FD 10"))))
    for f in quiet_frames:
        ecu.on_frame(f)
    assert any(T > 0 for T, _ in answers)
    for T, answer in answers:
        assert len(answer) == 1 and answer[0][:3] == h("62 FD 10")
        if T > 0:                                               # T / J overflows float32
            assert answer[0][-4:] == h("7F 80 00 00")


def test_a_stored_snapshot_that_does_not_fit_the_record_is_refused_not_raised(tmp_path):
    path = tmp_path / "dtc.nvm"
    Nvm(path).store({"dtcs": {"f_em_R": {"status": 0x2C, "aged": 0}},
                     "entries": [{"dtc": "f_em_R", "occurrences": 1, "aging": 0, "healing": 0,
                                  "snapshots": {"1": {"vehicle_speed": 10.0}}}]})
    t = Probe(_ecu(nvm=Nvm(path)))
    assert t.ask("19 03") == [h("59 03 1A 02 00 01")]
    assert t.ask("19 04 1A 02 00 FF") == _nrc(0x19, 0x10)               # generalReject
    assert t.ask("19 06 1A 02 00 01") == [h("59 06 1A 02 00 68 01 01")]


def test_a_locked_server_never_sends_the_all_zero_seed():
    seeds = iter([bytes(4), SEED])
    t = Probe(_ecu())
    t.server.seed_source = lambda n: next(seeds)
    assert t.ask("10 03") == [h("50 03 00 32 01 F4")]
    assert t.ask("27 01") == [h("67 01") + SEED]          # zero means unlocked: drawn again
    assert t.ask(h("27 02") + KEY) == [h("67 02")]


SERVICES = [0x10, 0x3E, 0x11, 0x22, 0x2E, 0x19, 0x14, 0x85, 0x27]


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(SERVICES), st.binary(max_size=10), st.booleans(),
                          st.floats(0.0, 30.0)), min_size=1, max_size=6))
def test_any_request_gets_a_response_of_its_service_or_none(requests):
    ecu = _ecu()
    _memory(ecu)
    t = Probe(ecu)
    t.unlock()
    for sid, rest, functional, dt in requests:
        t.now += dt
        for response in t.ask(bytes((sid,)) + rest, functional):
            assert response[0] == sid + 0x40 or (response[:2] == bytes((0x7F, sid))
                                                 and len(response) == 3)


def _long_response_exchange(fcs: list[bytes]) -> tuple[list[can.Message], list[float]]:
    """19 0A (every supported DTC, a multi-frame response) over UdsTransport; the tester
    answers the first frame with ``fcs``; the frames the ECU sent and when."""
    import time
    sent: list[tuple[float, can.Message]] = []
    transport = UdsTransport(UdsServer(_ecu(), seed_source=lambda n: SEED[:n]),
                             lambda m: sent.append((time.monotonic(), m)))

    def tester(data: bytes) -> None:
        transport.receive(can.Message(arbitration_id=diag.PHYSICAL_REQUEST_ID, data=data,
                                      is_extended_id=True))
    tester(h("02 19 0A") + b"\xCC" * 5)
    deadline = time.monotonic() + 5.0
    answered = False
    while time.monotonic() < deadline:
        transport.process()
        if not answered and any(m.data[0] >> 4 == 1 for _, m in sent):
            for fc in fcs:
                tester(fc)
                transport.process()
            answered = True
        if answered and not transport.busy:
            break
        time.sleep(0.001)
    return [m for _, m in sent], [t for t, m in sent if m.data[0] >> 4 == 2]


def test_flow_control_wait_frames_are_honoured():
    """Before: can-isotp ran with wftmax 0, so a WAIT dropped the response."""
    frames, _ = _long_response_exchange([h("31 00 00") + b"\xCC" * 5] * 3 + [h("30 00 00") + b"\xCC" * 5])
    n = (frames[0].data[0] & 0x0F) << 8 | frames[0].data[1]
    assert frames[0].data[0] >> 4 == 1 and len(frames) == 1 + -(-(n - 6) // 7)


@pytest.mark.slow
@pytest.mark.parametrize("stmin", [0x80, 0xF0, 0xFA, 0xFF])
def test_a_reserved_stmin_is_taken_as_127_ms(stmin):
    """ISO 15765-2: a reserved separation time is the longest one. Before: the response
    was aborted."""
    frames, times = _long_response_exchange([bytes((0x30, 0x00, stmin)) + b"\xCC" * 5])
    n = (frames[0].data[0] & 0x0F) << 8 | frames[0].data[1]
    assert len(frames) == 1 + -(-(n - 6) // 7)
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert gaps and min(gaps) >= 0.126, gaps
