"""A DTC is written one way everywhere: the ISO 15031-6 form with its J1939 SPN and FMI
beside it (before: 1A0400 in the ECU's summary, P1A04-00 in the tester); a freeze frame
holds a vehicle speed a truck can have (before: -1.37 km/h at a standstill)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from buslib import DB, feed, plant_frames
from ecu_diag.calibration import load_calibration
from ecu_diag.ecu import Ecu
from truckbus import diag

CAL = load_calibration()


def test_the_iso_15031_6_form():
    assert diag.dtc_code(0xC10000) == "U0100-00"
    assert diag.dtc_code(0x1A0400) == "P1A04-00"
    assert diag.dtc_code(0x062F00) == "P062F-00"


@pytest.mark.slow
def test_the_ecus_summary_writes_a_dtc_as_the_tester_does(tmp_path):
    run = {"cycle": "ftp75", "seed": 3, "duration_s": 40.0,
           "faults": [{"name": "f_em_R", "start_s": 15.0, "magnitude": 2.0}]}
    ecu = Ecu(DB, CAL, 1)
    feed(ecu, plant_frames(run))
    (d,) = ecu.report()["dtcs"]
    assert d["dtc"] == diag.dtc_code(int(d["uds"], 16)) == "P1A02-00"
    scenario, log = tmp_path / "r.toml", tmp_path / "r.log"
    scenario.write_text('cycle = "ftp75"\nduration_s = 40\nseed = 3\n[[faults]]\n'
                        'name = "f_em_R"\nstart_s = 15.0\nmagnitude = 2.0\n')
    subprocess.run([sys.executable, "-m", "plant_sim", "run", str(scenario), "--log", str(log),
                    "--quiet"], check=True, timeout=120)
    p = subprocess.run([sys.executable, "-m", "ecu_diag", "replay", str(log), "--system", "1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = [ln.strip() for ln in p.stdout.splitlines() if ln.strip().startswith("DTC ")]
    assert lines and lines[0].startswith(f"DTC P1A02-00 (SPN {d['spn']} FMI {d['fmi']};"), lines


def test_a_freeze_frame_speed_is_not_below_zero():
    ecu = Ecu(DB, CAL, 1)
    feed(ecu, plant_frames({"cycle": "ftp75", "seed": 3, "duration_s": 2.0}))
    ecu._values = {**ecu._values, "w_w": -0.2}
    assert ecu._snapshot()["vehicle_speed"] == 0.0
