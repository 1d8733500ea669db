"""The compiled plant is the interpreted one: the same model functions run by numba and
by CPython (NUMBA_DISABLE_JIT=1) give every tick's signals and energy bit for bit."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from plant_sim.scenario import build
from plant_sim.simulator import Simulator

pytestmark = pytest.mark.slow      # drives whole cycles (make check leaves it out)

# 60 s of FTP75: pulling away, gear changes with clutch slip and lock, a parameter fault
# and a sensor offset switched on mid-run
SCENARIO = {"cycle": "ftp75", "seed": 7, "duration_s": 60.0,
            "faults": [{"name": "f_em_ki", "start_s": 25.0, "magnitude": 0.8},
                       {"name": "f_U_batt_sens_a", "start_s": 40.0, "magnitude": 5.0}]}

RUN = f"""
import sys, numpy as np
from plant_sim.scenario import build
from plant_sim.simulator import Simulator
r = Simulator(build("compiled", {SCENARIO!r}, None)).run()
np.savez(sys.argv[1], data=r.data, energy=[r.energy[k] for k in sorted(r.energy)],
         ke=r.kinetic_energy)
"""


def test_compiled_plant_is_bit_for_bit_the_interpreted_one(tmp_path):
    out = tmp_path / "interpreted.npz"
    subprocess.run([sys.executable, "-c", RUN, str(out)], check=True, timeout=600,
                   env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    ref = np.load(out)
    r = Simulator(build("compiled", SCENARIO, None)).run()
    assert len(set(r["gear"])) >= 4 and not r["clutch_locked"].all()   # the modes were met
    assert np.array_equal(r.data, ref["data"])
    assert np.array_equal([r.energy[k] for k in sorted(r.energy)], ref["energy"])
    assert np.array_equal(r.kinetic_energy, ref["ke"])


# the other concepts, compiled from their copies (plant_sim.vehicle): 40 s of FTP75,
# the first launch included
OTHERS = {"cycle": "ftp75", "seed": 7, "duration_s": 40.0}


@pytest.mark.parametrize("vehicle", ["truck_mild1", "city_bus_series"])
def test_each_concept_compiled_is_bit_for_bit_the_interpreted_one(tmp_path, vehicle):
    scenario = {**OTHERS, "vehicle": vehicle}
    run = RUN.replace(repr(SCENARIO), repr(scenario))
    out = tmp_path / "interpreted.npz"
    subprocess.run([sys.executable, "-c", run, str(out)], check=True, timeout=600,
                   env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    ref = np.load(out)
    r = Simulator(build("compiled", scenario, None)).run()
    assert r["v"].max() > 5.0                          # it drove off
    assert np.array_equal(r.data, ref["data"])
    assert np.array_equal([r.energy[k] for k in sorted(r.energy)], ref["energy"])
