"""The evaluation's false-alarm rates come with their one-sided 95 % Clopper-Pearson
upper bound, checked against values worked out by hand."""

from __future__ import annotations

from math import comb

import pytest

from bench.summary import system_table
from bench.stats import upper_bound


@pytest.mark.parametrize("n, bound", [(3, 0.6316), (10, 0.2589), (100, 0.0295)])
def test_upper_bound_without_alarms_is_one_minus_alpha_to_the_one_over_n(n, bound):
    # k = 0: (1 - p)^n = 0.05, so p = 1 - 0.05^(1/n)
    assert upper_bound(0, n) == pytest.approx(bound, abs=5e-5)


@pytest.mark.parametrize("k, n", [(1, 10), (2, 3), (5, 20)])
def test_upper_bound_leaves_five_percent_for_k_or_fewer_alarms(k, n):
    p = upper_bound(k, n)
    assert sum(comb(n, i) * p ** i * (1 - p) ** (n - i) for i in range(k + 1)) == pytest.approx(0.05)


def test_upper_bound_is_one_when_every_run_alarms():
    assert upper_bound(3, 3) == 1.0


def _fault_free_rows(n: int, alarms: int) -> list[dict]:
    return [{"system": 1, "scenario": "fault_free", "fault": None, "seed": i, "fault_time_s": None,
             "detection_time_s": None, "isolation_time_s": None, "first_isolation_time_s": None,
             "false_alarm": i < alarms, "activation": {"T1": 1.0}, "confirmed_dtcs": []}
            for i in range(n)]


@pytest.mark.parametrize("n, alarms, cell", [(3, 0, "0/3 (≤ 63 %)"), (10, 1, "1/10 (≤ 39 %)"),
                                             (2, 2, "2/2 (≤ 100 %)")])
def test_report_shows_false_alarms_with_their_upper_bound(n, alarms, cell):
    text = "\n".join(system_table(_fault_free_rows(n, alarms), 1))
    assert f"| fault_free | {cell} |" in text
