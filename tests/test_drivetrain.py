"""Idle, clutch and gear behaviour of the driveline."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import run


@pytest.fixture(scope="module")
def first_300_s():
    return run({"cycle": "ftp75", "seed": 1, "duration_s": 300})


def test_engine_idles_at_50_rad_s_at_a_standstill(first_300_s):
    r = first_300_s
    still = (r["gear"] == 0) & (r["v"] < 0.01) & (r["time_s"] > 130) & (r["time_s"] < 160)
    assert still.sum() > 2000
    assert r["w_ice"][still].mean() == pytest.approx(50.0, abs=1.0)
    assert np.all(r["fuel_rate"][still] > 0)


def test_gears_follow_the_shift_table_with_the_clutch_pressed_at_each_change(first_300_s):
    r = first_300_s
    g, v = r["gear"], r["v"]
    up = [0.01, 1.5, 2.5, 4.0, 6.0, 8.0, 10.5, 13.0, 15.0, 17.0, 19.0, 22.0]
    change = np.flatnonzero(np.diff(g)) + 1
    assert len(change) > 20
    for k in change:
        assert r["clutch"][k] == 0.0
        if g[k] > g[k - 1] >= 1:
            assert v[k] > up[int(g[k]) - 1]     # decided on the speed of that tick
    assert g.max() == 12 and np.all((g >= 0) & (g <= 12))


def test_overloaded_clutch_slips_instead_of_passing_more_than_its_capacity():
    T_max = 1500.0
    r = run({"cycle": "ftp75", "seed": 1, "duration_s": 300,
             "vehicle": {"clutch": {"T_max": T_max}}})
    locked = r["clutch_locked"]
    assert np.mean(np.abs(r["T_clutch"]) > T_max * 1.0001) < 0.001
    assert np.sum(np.abs(np.diff(locked))) <= 2 * np.sum(np.diff(r["gear"]) != 0) + 2
    slipping = (locked == 0) & (r["clutch"] == 1) & (r["T_ice"] > T_max + 100)
    assert slipping.sum() > 100
    assert np.all(r["w_ice"][slipping] > r["w_em"][slipping])     # the engine runs ahead
