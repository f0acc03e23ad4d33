"""The comparisons' interval estimates against what they promise: the bootstrap interval of a
median covers the true median about as often as its confidence says, on suites of one case per
trajectory and of several seeds; the same seed gives the same interval; resamples keep each
trajectory's cases together; the paired statistics are what they say."""

from __future__ import annotations

import numpy as np
import pytest

from flatloops.runner.statistics import (
    bootstrap,
    interquartile_mean,
    median_ratio,
    paired_bootstrap,
    performance_profile,
    probability_of_improvement,
    seed_of,
)


@pytest.mark.parametrize("seeds", [1, 3])
def test_the_median_s_interval_covers_the_true_median_as_often_as_its_confidence(seeds):
    """400 synthetic suites of 8 trajectories (each its own level, lognormal around e^mu) x
    ``seeds`` cases (their spread around it): the 95 % interval of the median covers the
    population's median in 88-99 % of them (the percentile bootstrap of a median of 8 groups
    under-covers a little; 400 suites resolve about +-2 %). The population: the median of a
    trajectory level times a seed factor, found by a large sample."""
    rng = np.random.default_rng(1)
    mu = -3.0
    truth = np.median(np.exp(mu + 0.8 * rng.standard_normal(200_000)
                             + (0.3 * rng.standard_normal(200_000) if seeds > 1 else 0.0)))
    covered = 0
    for k in range(400):
        levels = mu + 0.8 * rng.standard_normal((8, 1))
        cases = np.exp(levels + (0.3 * rng.standard_normal((8, seeds)) if seeds > 1 else 0.0))
        interval = bootstrap(cases, np.nanmedian, resamples=1000, seed=k)
        covered += interval.low <= truth <= interval.high
    assert 0.88 <= covered / 400 <= 0.99, covered


def test_the_same_seed_gives_the_same_interval_bitwise_and_another_seed_another():
    cases = np.random.default_rng(0).normal(size=(8, 3))
    one, two = (bootstrap(cases, np.nanmedian, seed=7) for _ in range(2))
    assert (one.low, one.high, one.value) == (two.low, two.high, two.value)
    # (a median's resamples take a few order statistics: a mean's show another seed's draws)
    assert bootstrap(cases, np.mean, seed=8).low != bootstrap(cases, np.mean, seed=7).low
    assert seed_of("arm", "ctc", "noise") == seed_of("arm", "ctc", "noise") != seed_of("arm", "pd", "noise")


def test_resamples_keep_each_trajectorys_cases_within_it():
    """Two trajectories, one of three 1s and one of large values: a resample draws each case
    from within its trajectory, so its count of 1s is 0, 3 or 6 (none, one or both draws of the
    first trajectory), never another."""
    from flatloops.runner.statistics import _resamples

    values = np.array([1.0, 1.0, 1.0, 10.0, 20.0, 30.0])
    drawn = _resamples([3, 3], 2000, np.random.default_rng(0))
    counts = set((values[drawn] == 1.0).sum(axis=1).tolist())
    assert counts == {0, 3, 6}
    uneven = _resamples([1, 4], 200, np.random.default_rng(0))  # groups of other sizes: one by one
    assert {len(idx) for idx in uneven} <= {2, 5, 8} and all((idx < 5).all() for idx in uneven)


def test_the_paired_statistics_are_what_they_say():
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    b = np.array([2.0, 2.0, 1.0, 5.0, 9.0, 1.0, 8.0, 9.0])
    assert probability_of_improvement(a, b) == (5 + 0.5) / 8  # 5 wins, 1 tie
    assert probability_of_improvement([np.nan, 1.0], [1.0, np.nan]) == 0.5  # a failure loses
    assert median_ratio(a, b) == np.median(a) / np.median(b)
    assert median_ratio(np.array([1.0, np.nan, 3.0]), np.array([2.0, 2.0, 2.0])) == 1.0  # failures left out
    assert interquartile_mean(np.arange(8.0)) == np.mean([2, 3, 4, 5])
    assert interquartile_mean(np.arange(10.0)) == np.mean([2, 3, 4, 5, 6, 7])  # floor(2.5) cut
    assert performance_profile([0.5, 1.0, 2.0, 4.0], [0.25, 1.0, 3.0, 10.0]).tolist() == [0, 0.5, 0.75, 1]
    # a known effect: A's error half B's on every case; the ratio's interval is 0.5 itself
    b_cases = np.random.default_rng(2).lognormal(0, 1, size=(8, 3))
    interval = paired_bootstrap(0.5 * b_cases, b_cases, median_ratio, seed=3)
    assert interval.value == pytest.approx(0.5) and interval.high == pytest.approx(0.5)
    assert interval.excludes(1.0)
    # two equal controllers: a probability of improvement of a half, its interval holding it
    equal = paired_bootstrap(b_cases, b_cases, probability_of_improvement)
    assert equal.value == 0.5 and not equal.excludes(0.5)


def _rows(controller: str, errors, status: str = "ok") -> list[dict]:
    """Rows of one system and scenario: ``errors`` (trajectories x seeds) of ``controller``."""
    return [{"system": "arm", "controller": controller, "scenario": "noise", "trajectory": t + 1, "seed": s,
             "status": status if status != "ok" or e is not None else "diverged",
             "metrics": {"rms_e13": e, "max_e13": e}}
            for t, row in enumerate(errors) for s, e in enumerate(row)]


def test_a_ratio_cell_carries_its_interval_and_is_bold_where_it_excludes_1():
    from bench.leaderboard import ratio_table, score_table

    base = np.random.default_rng(4).lognormal(-4, 1, size=(8, 3))
    rows = (_rows("flatness", base) + _rows("flatness-i", 0.5 * base) + _rows("ctc", base)
            + _rows("smc", base * np.random.default_rng(5).lognormal(0, 0.05, size=(8, 3))))
    table = ratio_table(rows)
    assert "| arm | flatness-i | **0.5 [0.5, 0.5]** |" in table  # half on every case: certain
    assert "| arm | ctc | 1 [1, 1] |" in table  # the baseline itself: no evidence of a difference
    smc = next(line for line in table.splitlines() if "| smc |" in line)
    assert "**" not in smc  # a noise of 5 % around 1: its interval holds 1
    assert table == ratio_table(rows)  # seeded per cell: the same, bitwise
    scores = score_table(rows)
    assert "| arm | flatness-i | 2 [2, 2] | 0/24 | 0.5 |" in scores
    # a law failing on a third of the cases scores 0 there: its IQM falls, its worst half is inf
    failing = [list(r) for r in 0.5 * base]
    for row in failing[:3]:
        row[:] = [None] * 3
    lines = score_table(_rows("flatness", base) + _rows("pd", failing)).splitlines()
    pd = next(line for line in lines if "| pd |" in line)
    assert "| 9/24 | inf |" in pd


def test_performance_profiles_count_the_cases_within_tau():
    from bench.plot_profiles import TAUS, profiles

    base = np.ones((4, 1))
    mine = np.array([[0.5], [1.0], [2.0], [None]], dtype=object)
    curves = profiles(_rows("flatness", base) + _rows("pd", mine))["arm"]
    at = lambda tau: curves["pd"][np.searchsorted(TAUS, tau)]  # noqa: E731
    assert at(1.0) == 0.5 and at(3.0) == 0.75 and curves["pd"][-1] == 0.75  # the failure never counts
    below = np.searchsorted(TAUS, 1.0) - 1  # the tau just below 1: only the case at 0.5 is within
    assert curves["pd"][below] == 0.25 and curves["flatness"][below + 1] == 1.0
