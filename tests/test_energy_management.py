"""Energy management behaves as spec 3.11."""

from __future__ import annotations

import numpy as np
import pytest

from plant_sim.params import load_parameter_file, values

from conftest import run

P = values(load_parameter_file())


@pytest.mark.parametrize("name", ["ftp75_run", "eudc_run"])
def test_soc_stays_between_soc_ref_minus_0_02_and_the_upper_limit(name, request):
    soc = request.getfixturevalue(name)["SoC"]
    assert soc.min() >= P["controller"]["SoC_ref"] - 0.02
    assert soc.max() <= P["controller"]["SoC_upper_limit"]


def test_em_regenerates_when_braking(ftp75_run):
    r = ftp75_run
    braking = (r["T_demand"] < 0) & (r["gear"] > 0) & (r["v"] > 1.0)
    assert braking.sum() > 2000
    regen = braking & (r["T_em"] < -5.0)
    assert regen.sum() / braking.sum() > 0.8
    assert np.all(r["I_batt"][regen & (r["T_em"] < -50.0)] < 0)   # charging


def test_no_fuel_while_the_em_alone_propels(ftp75_run):
    r = ftp75_run
    idle_band = P["engine"]["w_idle"] + P["engine"]["w_idle_offset"]
    em_alone = (r["T_em"] > 5.0) & (r["T_ice_req"] < P["engine"]["T_cutoff"]) \
        & (r["w_ice_sens"] >= idle_band)
    assert em_alone.sum() > 200          # about 6 s on FTP75 (docs/model.md)
    assert np.all(r["fuel_rate"][em_alone] == 0.0)


def test_em_never_propels_below_soc_ref():
    r = run({"cycle": "ftp75", "duration_s": 300, "seed": 3,
             "vehicle": {"buffer": {"SoC_init": 0.45}}})
    assert r["SoC_est"].max() < P["controller"]["SoC_ref"]
    assert r["T_em_req"].max() <= 0.0            # regeneration only
    assert r["T_em_req"].min() < -50.0


def test_em_share_caps_propulsion_at_140_Nm_with_the_ice_connected(ftp75_run):
    r = ftp75_run
    hybrid = ((r["clutch"] >= 1) & (r["gear"] > 0) & (r["T_demand"] > 0))[1:]
    T = r["T_em_req"]
    assert hybrid.sum() > 10000
    # the target is at most 0.7 * 200 Nm; above it the filtered request only decays
    assert np.all(T[1:][hybrid] <= np.maximum(T[:-1][hybrid], 0.7 * 200.0) + 1e-9)
    assert T[1:][hybrid].max() > 0.7 * 200.0 - 1.0
