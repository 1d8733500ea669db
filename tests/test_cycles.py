from __future__ import annotations

import numpy as np
import pytest

from plant_sim.cycles import CycleError, eudc, ftp75, load_cycle, _udds


def test_udds_resource_is_the_epa_trace():
    t, v = _udds()
    assert len(t) == 1370 and t[-1] == 1369
    assert np.trapezoid(v, t) / 1000 == pytest.approx(11.99, abs=0.005)
    assert v.max() * 3.6 == pytest.approx(91.25, abs=0.01)


def test_ftp75_is_udds_then_its_first_505_s():
    c = ftp75()
    assert c.duration_s == 1874
    t, v = _udds()
    assert np.allclose(c.speed_mps[c.time_s > 1369], v[(t > 0) & (t <= 505)])
    assert c.distance_km == pytest.approx(11.99 + 5.78, abs=0.03)


def test_eudc_is_400_s_6_955_km_max_120_kmh():
    c = eudc()
    assert c.duration_s == 400
    assert c.distance_km == pytest.approx(6.955, abs=0.001)
    assert c.speed_mps.max() * 3.6 == pytest.approx(120)


def test_user_csv_with_slope_in_percent(tmp_path):
    f = tmp_path / "hill.csv"
    f.write_text("time_s,speed_kmh,slope_percent\n0,0,0\n10,36,2\n20,36,2\n")
    c = load_cycle(str(f))
    assert c.duration_s == 20
    assert c.sample(np.array([15.0]))[0][0] == pytest.approx(10.0)
    assert c.slope_rad[-1] == pytest.approx(np.arctan(0.02))


@pytest.mark.parametrize("text, where", [
    ("time_s,speed\n0,0\n", "missing column 'speed_kmh'"),
    ("time_s,speed_kmh\n0,0\n5,abc\n", ":3: not a number"),
    ("time_s,speed_kmh\n0,0\n5,-1\n", ":3: speed_kmh must be >= 0"),
    ("time_s,speed_kmh\n0,0\n5,1\n5,2\n", ":4: time_s must increase"),
    ("time_s,speed_kmh\n1,0\n5,1\n", ":2: time_s must start at 0"),
    ("time_s,speed_kmh\n0,0\n", "at least two rows"),
    ("time_s,speed_kmh,grade\n0,0,0\n1,1,0\n", "unknown column(s) grade"),
])
def test_bad_csv_is_refused_with_line_and_reason(tmp_path, text, where):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(CycleError, match=None) as exc:
        load_cycle(str(f))
    assert str(f) in str(exc.value) and where in str(exc.value)


def test_unknown_cycle_name_lists_the_choices():
    with pytest.raises(CycleError, match="ftp75, eudc"):
        load_cycle("wltp")
