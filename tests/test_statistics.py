"""Aggregate statistics on hand-made scores: IQM, probability of improvement, intervals, profiles."""

from __future__ import annotations

import numpy as np
import pytest

from tb3rl.analysis.statistics import (
    improvement_interval,
    interval_text,
    iqm,
    iqm_interval,
    performance_profile,
    probability_of_improvement,
)


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    assert iqm([0, 1, 2, 3, 4, 5, 6, 100]) == pytest.approx(3.5)  # 2, 3, 4, 5: the outlier does not count
    assert iqm([100] * 5) == 100.0


def test_probability_of_improvement_counts_ties_half() -> None:
    assert probability_of_improvement([1, 2], [0, 0]) == 1.0
    assert probability_of_improvement([0, 1], [0, 1]) == 0.5
    assert probability_of_improvement([100, 90], [100, 95]) == pytest.approx((0.5 + 1 + 0 + 0) / 4)


def test_intervals_hold_the_point_and_are_reproducible() -> None:
    strata = [[100, 100, 100, 100, 100], [82, 94, 99, 93, 95]]
    point, low, high = iqm_interval(strata)
    assert low <= point <= high and point == pytest.approx(iqm(np.concatenate(strata)))
    assert iqm_interval(strata) == (point, low, high)  # seeded
    assert iqm_interval([[100] * 5]) == (100.0, 100.0, 100.0)  # nothing to resample
    better = improvement_interval([[90, 95, 99, 97, 96]], [[10, 20, 15, 30, 25]])
    assert better[0] == 1.0 and better[1] == 1.0  # every resample keeps X above Y
    level = improvement_interval([[82, 94, 99, 93, 95]], [[99, 100, 98, 99, 99]])
    assert level[0] == pytest.approx(0.1) and level[1] < 0.5 and level[2] < 0.5  # DQN ahead in every resample
    # averaged over two worlds: the mean of the per-world probabilities
    both = improvement_interval([[1, 2], [0, 0]], [[0, 0], [1, 1]])
    assert both[0] == pytest.approx(0.5)


def test_a_world_with_one_run_has_no_interval() -> None:
    assert iqm_interval([[90, 95, 99], [80]]) is None  # a sweep still training: one run of a cell done
    assert improvement_interval([[90, 95]], [[80]]) is None
    assert interval_text(None) == "-"


def test_performance_profile_is_the_fraction_at_or_above() -> None:
    profile = performance_profile([50, 90, 100], np.array([0, 60, 95, 100, 101]))
    assert profile.tolist() == pytest.approx([1.0, 2 / 3, 1 / 3, 1 / 3, 0.0])
