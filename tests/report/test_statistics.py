"""The statistics rule behind every finding: sample std, exact permutation p, range separation,
and the verdicts (with the minimum number of runs a group needs)."""

from __future__ import annotations

import math

import pytest

from morph_rl.analysis.statistics import (
    MIN_RUNS,
    all_runs,
    permutation_p,
    sample_stats,
    separated,
    verdict,
)


def test_sample_stats_use_ddof_1_and_keep_missing_values_as_none():
    stats = sample_stats([1.0, 3.0, None, math.nan])
    assert stats["n"] == 2 and stats["mean"] == 2.0
    assert stats["std"] == pytest.approx(math.sqrt(2.0))  # population std would be 1.0
    assert stats["values"] == [1.0, 3.0, None, None]
    assert sample_stats([5.0])["std"] is None


def test_the_exact_permutation_p_of_three_against_three_separated_runs_is_one_tenth():
    assert permutation_p([1, 2, 3], [10, 11, 12]) == pytest.approx(2 / 20)
    assert permutation_p([1, 2], [10, 11]) == pytest.approx(2 / 6)
    assert permutation_p([1, 2, 3], [1, 2, 3]) == 1.0
    assert permutation_p([], [1.0]) is None


def test_a_run_that_never_got_there_ranks_above_every_finite_value():
    assert separated([1e6, 2e6], [math.inf, math.inf]) == "below"
    assert permutation_p([1e6, 2e6, 3e6], [math.inf] * 3) == pytest.approx(0.1)


def test_overlapping_ranges_are_inconclusive_and_separated_ones_decide_by_direction():
    assert verdict([1, 5, 9], [4, 6, 8], "below")["verdict"] == "inconclusive"
    assert verdict([1, 2, 3], [4, 5, 6], "below")["verdict"] == "reproduced"
    assert verdict([7, 8, 9], [4, 5, 6], "below")["verdict"] == "not reproduced"


def test_fewer_than_min_runs_a_group_is_never_a_finding():
    assert MIN_RUNS == 3
    result = verdict([1, 2], [4, 5, 6], "below")
    assert result["separated"] == "below" and result["verdict"] == "too few runs"
    assert all_runs([True, True]) == "too few runs"
    assert all_runs([True, True, True]) == "reproduced"
    assert all_runs([False, False, False]) == "not reproduced"
    assert all_runs([True, False, True]) == "inconclusive"
    assert all_runs([True, None, True]) == "inconclusive"
