"""What the figures show a diagnostician first: the fault time, the detection, isolation
and DTC times, the injected fault among the candidates, residuals with units, the runs
that never got there, and the battery in the plant's plot. The figures are drawn and
read back from matplotlib before they are closed."""

from __future__ import annotations

import numpy as np
import pytest

from bench import figures
from bench.loop import Trace


@pytest.fixture
def drawn(monkeypatch):
    """The figures drawn, kept open."""
    kept = []
    monkeypatch.setattr(figures.plt, "close", kept.append)
    return kept


def _trace() -> Trace:
    n, dt = 800, 0.0125
    tick = np.arange(n)
    r = np.zeros((n, 2))
    T = np.zeros((n, 2))
    T[400:, 1] = 5.0
    cand = np.where(tick >= 410, 0b10, 0)
    dtcs = [{"name": "f_b", "events": [{"tick": 420, "time_s": 5.25, "event": "set"},
                                       {"tick": 500, "time_s": 6.25, "event": "confirmed"}]}]
    return Trace(tick, r, np.zeros((n, 2)), T, np.ones((n, 2), bool), T > 1.0, cand,
                 np.zeros(n, int), ["T1", "T2"], ["f_a", "f_b"], [1.0, 1.0], dt, dtcs, {})


def test_a_run_shows_the_fault_the_times_and_the_injected_fault(drawn, tmp_path):
    row = {"fault": "f_b", "fault_time_s": 4.9, "detection_time_s": 5.0,
           "isolation_time_s": 5.125}
    figures.plot_trace(_trace(), tmp_path / "run.png", "S", row, {"T1": "V", "T2": "N m"})
    assert (tmp_path / "run.png").stat().st_size > 0
    ax = drawn[0].axes
    marks = ax[0].get_legend().get_texts()
    assert [t.get_text() for t in marks] == ["fault 4.9 s", "detected 5.0 s", "isolated 5.1 s",
                                             "DTC set 5.2 s", "DTC confirmed 6.2 s"]
    labels = {t.get_text(): t for t in ax[0].get_yticklabels()}
    assert labels["f_b  (injected)"].get_fontweight() == "bold" and "f_a" in labels
    assert [t.get_text() for t in ax[1].get_legend().get_texts()] == ["T1 [V]", "T2 [N m]"]
    for a in ax:                                # every legend beside its axes, not on the data
        legend = a.get_legend()
        assert legend is None or legend.get_bbox_to_anchor().x0 > a.get_window_extent().x1


def test_a_cdf_says_never_with_a_count(drawn, tmp_path):
    figures.plot_delay_cdfs({"f_a": ([1.0, 2.0], [3.0], 3), "f_b": ([4.0], [], 3)},
                            tmp_path / "cdf.png", "S")
    det, iso = drawn[0].axes[:2]
    assert [t.get_text() for t in det.get_legend().get_texts()] == [
        "f_a (2/3, never: 1)", "f_b (1/3, never: 2)"]
    assert "f_b: never (3 of 3 runs)" in iso.texts[0].get_text()


@pytest.mark.slow
def test_the_plants_plot_shows_the_battery_and_the_fault(monkeypatch, tmp_path):
    from conftest import run
    from plant_sim import plot
    kept = []
    monkeypatch.setattr(plot.plt, "close", kept.append)
    r = run({"cycle": "eudc", "duration_s": 20.0, "seed": 1,
             "faults": [{"name": "f_batt_sc", "start_s": 10.0, "magnitude": 0.5}]})
    plot.plot_run(r, tmp_path / "run.png")
    ax = kept[0].axes
    ylabels = [a.get_ylabel() for a in ax]
    assert "battery voltage [V]" in ylabels and "SoC [-]" in ylabels
    assert "battery current [A], > 0 discharges" in ylabels
    assert "f_batt_sc 0.5 at 10 s" in [t.get_text() for t in ax[0].get_legend().get_texts()]
