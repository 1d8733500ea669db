"""The DTC memory outlives the run (``--nvm``): two redundant copies with a CRC-32, the
newest valid one read back, a corrupted or torn copy falling back to the other, both bad
giving an empty memory and the NVM-integrity DTC; a new run is a new operation cycle
with the stored bits; the file is written only when the stored memory changes."""

from __future__ import annotations

import pytest

from buslib import DB, feed, plant_frames
from ecu_diag.calibration import load_calibration
from ecu_diag.dem import (CONFIRMED, FAILED_SINCE_CLEAR, NOT_COMPLETED_THIS_CYCLE, PENDING,
                          TEST_FAILED, TF_THIS_CYCLE, WARNING, Dem)
from ecu_diag.ecu import Ecu
from ecu_diag.nvm import MAGIC, Nvm, NvmError, decode_block, encode_block

CAL = load_calibration()
FAULT_RUN = {"cycle": "ftp75", "seed": 3, "duration_s": 40.0,
             "faults": [{"name": "f_em_R", "start_s": 15.0, "magnitude": 2.0}]}
QUIET_RUN = {"cycle": "ftp75", "seed": 3, "duration_s": 10.0}


def test_a_block_reads_back_and_any_flipped_bit_is_caught():
    block = encode_block(7, {"dtcs": {"f_pe": {"status": 8, "occurrences": 2}}})
    assert block.startswith(MAGIC) and decode_block(block) == (7, {"dtcs": {"f_pe": {
        "status": 8, "occurrences": 2}}})
    for i in range(len(block)):
        for bit in (0x01, 0x80):
            bad = bytearray(block)
            bad[i] ^= bit
            with pytest.raises(ValueError):
                decode_block(bytes(bad))
    with pytest.raises(ValueError):
        decode_block(block[:-1])


def test_the_newest_valid_copy_is_read_and_a_bad_one_falls_back(tmp_path):
    path = tmp_path / "dtc.nvm"
    nvm = Nvm(path)
    assert nvm.load().payload is None and nvm.load().problem is None     # nothing yet
    nvm.store({"dtcs": {}, "n": 1})
    nvm.store({"dtcs": {}, "n": 2})
    assert Nvm(path).load().payload["n"] == 2
    second = tmp_path / "dtc.nvm.2"
    old = second.read_bytes()
    nvm.store({"dtcs": {}, "n": 3})
    second.write_bytes(old)                  # killed between the copies: the first is newer
    got = Nvm(path).load()
    assert got.payload["n"] == 3 and got.source == path and got.problem is None
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0x10               # the first copy rots: the second, older, is read
    path.write_bytes(bytes(raw))
    got = Nvm(path).load()
    assert got.payload["n"] == 2 and got.source == second and "CRC-32" in got.problem
    path.write_bytes(raw[:20])               # torn
    second.write_bytes(b"")
    got = Nvm(path).load()
    assert got.payload is None and "dtc.nvm:" in got.problem and "dtc.nvm.2:" in got.problem


def test_a_missing_folder_is_one_error_naming_the_file(tmp_path):
    with pytest.raises(NvmError, match="nowhere/dtc.nvm: folder .* does not exist"):
        Nvm(tmp_path / "nowhere" / "dtc.nvm")


def test_a_new_cycle_keeps_the_stored_bits_and_clears_the_cycles_own():
    dem = Dem(CAL["dtc"])
    for tick in range(0, 100):
        dem.report("f_pe", True, tick)
    assert dem.dtcs["f_pe"].status & CONFIRMED
    stored = dem.stored()
    again = Dem(CAL["dtc"])
    assert again.restore(stored) == []
    d = again.dtcs["f_pe"]
    assert d.status == PENDING | CONFIRMED | FAILED_SINCE_CLEAR | WARNING | NOT_COMPLETED_THIS_CYCLE
    assert not d.status & (TEST_FAILED | TF_THIS_CYCLE) and again.occurrences("f_pe") == 1
    assert again.restore({"dtcs": {"gone": {"status": 8, "aged": 0}}}) == ["gone"]
    with pytest.raises(ValueError, match="f_pe"):
        again.restore({"dtcs": {"f_pe": {"status": "x"}}})


def _ecu(path) -> Ecu:
    return Ecu(DB, CAL, 1, nvm=Nvm(path))


@pytest.mark.slow
def test_a_confirmed_dtc_survives_into_the_next_run(tmp_path):
    path = tmp_path / "dtc.nvm"
    first = _ecu(path)
    feed(first, plant_frames(FAULT_RUN))
    dtcs = {d["name"]: d for d in first.report()["dtcs"]}
    assert int(dtcs["f_em_R"]["status"], 16) & CONFIRMED
    writes = first.report()["nvm"]["writes"]
    assert 1 <= writes <= 5                       # first tick, set, confirmed: not every tick
    second = _ecu(path)
    r = second.nvm_report
    assert r["loaded_from"] == str(path) and r["entries"] >= 1 and not r["integrity_failed"]
    feed(second, plant_frames(QUIET_RUN))
    dtcs = {d["name"]: d for d in second.report()["dtcs"]}
    status = int(dtcs["f_em_R"]["status"], 16)
    assert status & CONFIRMED and not status & TEST_FAILED and dtcs["f_em_R"]["occurrences"] == 1
    assert "nvm_integrity" not in dtcs


@pytest.mark.slow
def test_both_copies_bad_start_empty_with_the_integrity_dtc(tmp_path):
    path = tmp_path / "dtc.nvm"
    feed(_ecu(path), plant_frames(FAULT_RUN))
    for copy in (path, tmp_path / "dtc.nvm.2"):
        copy.write_bytes(b"garbage")
    ecu = _ecu(path)
    assert ecu.nvm_report["integrity_failed"] and ecu.nvm_report["loaded_from"] is None
    feed(ecu, plant_frames(QUIET_RUN))
    dtcs = {d["name"]: d for d in ecu.report()["dtcs"]}
    assert set(dtcs) == {"nvm_integrity"}
    assert int(dtcs["nvm_integrity"]["status"], 16) & (TEST_FAILED | CONFIRMED) == TEST_FAILED | CONFIRMED
    # the next run finds the memory the last one wrote: intact, the DTC passes, in history
    later = _ecu(path)
    assert not later.nvm_report["integrity_failed"]
    feed(later, plant_frames(QUIET_RUN))
    status = int({d["name"]: d for d in later.report()["dtcs"]}["nvm_integrity"]["status"], 16)
    assert status & CONFIRMED and not status & TEST_FAILED


@pytest.mark.slow
def test_a_failing_write_keeps_the_memory_and_says_why(tmp_path):
    path = tmp_path / "dtc.nvm"
    ecu = _ecu(path)
    path.mkdir()                                 # a folder where the copy should go
    feed(ecu, plant_frames(FAULT_RUN))
    r = ecu.report()
    assert r["nvm"]["writes"] == 0 and r["nvm"]["write_errors"] >= 1
    assert "cannot write" in r["nvm"]["last_write_error"]
    assert [d["name"] for d in r["dtcs"]] == ["f_em_R"]


@pytest.mark.slow
def test_deeply_nested_content_with_a_valid_crc_is_an_invalid_copy(tmp_path):
    """A crafted block (nested 100 000 deep, its CRC right) is refused as content: the other
    copy is read; with both such, the memory starts empty. Before: RecursionError."""
    path = tmp_path / "dtc.nvm"
    feed(_ecu(path), plant_frames(FAULT_RUN))
    nested = b"[" * 100_000 + b"]" * 100_000
    body = MAGIC[:0] + b'{"dtcs":' + nested + b"}"
    import struct
    import zlib
    head = MAGIC + struct.pack("<II", 99, len(body)) + body
    path.write_bytes(head + struct.pack("<I", zlib.crc32(head)))
    ecu = _ecu(path)
    assert ecu.nvm_report["loaded_from"].endswith("dtc.nvm.2")
    assert "dtc.nvm: payload is not JSON" in ecu.nvm_report["problem"]
    assert not ecu.nvm_report["integrity_failed"]


@pytest.mark.slow
def test_a_valid_crc_over_another_schema_falls_back_to_the_other_copy(tmp_path):
    """Content that is JSON but no event memory makes that copy invalid, not the memory
    empty, as long as the other copy holds one. Before: the memory started empty."""
    path = tmp_path / "dtc.nvm"
    feed(_ecu(path), plant_frames(FAULT_RUN))
    path.write_bytes(encode_block(99, {"dtcs": {"f_em_R": {"status": "x"}}, "entries": []}))
    ecu = _ecu(path)
    assert ecu.nvm_report["loaded_from"].endswith("dtc.nvm.2")
    assert [d["name"] for d in ecu.report()["dtcs"]] == ["f_em_R"]


@pytest.mark.slow
@pytest.mark.parametrize("how", ["directory", "unreadable"])
def test_a_copy_that_cannot_be_read_refuses_the_start_and_is_not_overwritten(tmp_path, how):
    """An I/O error is not corrupt content: NvmError naming the copy, nothing written.
    Before: an empty memory, P062F, and the next write replaced the valid copies."""
    import os
    path = tmp_path / "dtc.nvm"
    feed(_ecu(path), plant_frames(FAULT_RUN))
    second = tmp_path / "dtc.nvm.2"
    before = path.read_bytes()
    if how == "directory":
        second.unlink()
        second.mkdir()
    else:
        if os.geteuid() == 0:
            pytest.skip("root reads a file without permission")
        second.chmod(0)
    with pytest.raises(NvmError, match="dtc.nvm.2: cannot read"):
        _ecu(path)
    assert path.read_bytes() == before


@pytest.mark.slow
def test_a_hard_reset_writes_only_when_the_memory_changed(tmp_path):
    """20 hard resets without a new event: the first settles the cycle, the rest find both
    copies holding the memory and write nothing. Before: 19 identical rewrites in 20."""
    path = tmp_path / "dtc.nvm"
    ecu = _ecu(path)
    feed(ecu, plant_frames(FAULT_RUN))
    written = ecu.nvm_report["writes"]
    stamp = (path.stat().st_mtime_ns, (tmp_path / "dtc.nvm.2").stat().st_mtime_ns)
    for _ in range(20):
        ecu.hard_reset()
    extra = ecu.nvm_report["writes"] - written
    assert extra <= 2 and ecu.nvm_report["unchanged"] >= 18, ecu.nvm_report
    if extra == 0:
        assert (path.stat().st_mtime_ns, (tmp_path / "dtc.nvm.2").stat().st_mtime_ns) == stamp
