"""The kill -9 soak (benchmarks/soak_nvm.py) at a small count: the real ECU process
killed at random moments of fault runs and in the middle of NVM writes, restarted on the
same file each time. The full counts run as a benchmark (docs/benchmarks.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ecu_diag.nvm import Nvm

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import soak_nvm  # noqa: E402


@pytest.mark.slow
def test_kills_at_random_moments_and_in_nvm_writes_lose_nothing(tmp_path):
    out = tmp_path / "soak.json"
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "soak_nvm.py"), "--kills", "4",
                        "--write-kills", "5", "--json", str(out)], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    r = json.loads(out.read_text())
    assert r["problems"] == [] and r["killed_in_the_write"] == 5 and r["kills"] == 4
    assert r["confirmed_f_pe_after"] >= 1


def test_the_soaks_checks_see_a_lost_dtc_a_changed_freeze_frame_and_bad_bits(tmp_path):
    nvm = tmp_path / "dtc.nvm"
    before = {"dtcs": {"f_pe": {"status": 0xAF & ~1, "aged": 0}},
              "entries": [{"dtc": "f_pe", "occurrences": 1, "aging": 0, "healing": 0,
                           "snapshots": {"1": {"tick": 5}}}]}
    Nvm(nvm).store(before)
    assert soak_nvm.check_memory(nvm, before)[1] == []
    Nvm(nvm).store({"dtcs": {}, "entries": []})
    assert soak_nvm.check_memory(nvm, before)[1] == [
        "f_pe: confirmed before the kill, not after (and not aged out)"]
    changed = json.loads(json.dumps(before))
    changed["entries"][0]["snapshots"]["1"]["tick"] = 6
    changed["dtcs"]["f_pe"]["status"] = 0x80 | 0x10          # indicator, not confirmed
    Nvm(nvm).store(changed)
    assert soak_nvm.check_memory(nvm, before)[1] == [
        "f_pe: the indicator requested without confirmation (0x90)",
        "f_pe: confirmed before the kill, not after (and not aged out)",
        "f_pe: freeze frame 1 changed"]
