"""The driver follows FTP75 and EUDC wherever the powertrain can; where it cannot, the
accelerator is at its stop and the truck is behind, not ahead."""

from __future__ import annotations

import numpy as np
import pytest

LAG_S = 5.0      # the speed deficit of a full-pedal stretch is caught up within this


def _limited(r) -> np.ndarray:
    """Ticks at full pedal or within LAG_S after one."""
    t, full = r["time_s"], r["acc"] >= 1.0
    last_full = np.maximum.accumulate(np.where(full, t, -np.inf))
    return t - last_full <= LAG_S


@pytest.mark.parametrize("name", ["ftp75_run", "eudc_run"])
def test_speed_error_small_where_the_powertrain_is_not_at_its_limit(name, request):
    r = request.getfixturevalue(name)
    err = (r["v_ref"] - r["v"]) * 3.6
    free = ~_limited(r)
    assert free.mean() > 0.6
    assert np.sqrt(np.mean(err[free] ** 2)) < 1.0
    assert np.abs(err[free]).max() < 5.0


@pytest.mark.parametrize("name", ["ftp75_run", "eudc_run"])
def test_large_errors_only_lag_behind_at_full_pedal(name, request):
    r = request.getfixturevalue(name)
    err = (r["v_ref"] - r["v"]) * 3.6
    big = np.abs(err) > 2.0
    assert np.all(_limited(r)[big])
    assert np.all(err[big] > 0)          # behind the reference: a lack of power


@pytest.mark.parametrize("name, rms_kmh, max_kmh", [("ftp75_run", 1.3, 11.0),
                                                    ("eudc_run", 1.4, 7.5)])
def test_whole_cycle_tracking_stays_at_its_measured_level(name, rms_kmh, max_kmh, request):
    # Whole-cycle figures include the power-limited stretches (docs/model.md: a 515 kW, 40 t
    # truck cannot follow FTP75's hill or EUDC's 100-120 km/h ramp).
    r = request.getfixturevalue(name)
    err = (r["v_ref"] - r["v"]) * 3.6
    assert np.sqrt(np.mean(err ** 2)) < rms_kmh
    assert np.abs(err).max() < max_kmh
