r"""Interval estimates for comparisons of controllers over a benchmark's cases, after Agarwal et al.,
"Deep Reinforcement Learning at the Edge of the Statistical Precipice" (NeurIPS 2021), written on
NumPy (rliable, their library, is unmaintained and draws from NumPy's global generator).

A suite's cases are grouped by **trajectory** (a trajectory's seeds, or its one case in a
deterministic scenario). The bootstrap here is **two-stage**: each resample draws the trajectories
with replacement, then within each drawn trajectory its cases with replacement (its own count),
and recomputes the statistic; the interval is the percentile interval of the resamples. Resampling
only within trajectories (rliable's stratified bootstrap, runs within tasks) would leave a
deterministic scenario, one case per trajectory, with an interval of zero width: the uncertainty a
reviewer asks about there is that of the choice of references, which the first stage carries (a
test checks the coverage on synthetic suites of both kinds).

Every resample draws from ``numpy.random.default_rng(seed)``: the same seed gives the same interval,
bitwise; :func:`seed_of` gives a comparison a seed of its own from its name (a table's cells do
not depend on their order).

- :func:`bootstrap`: a statistic of one controller's cases, with its interval;
- :func:`paired_bootstrap`: a statistic of two controllers' errors on the same cases (the pairs
  resampled together): :func:`median_ratio`, :func:`probability_of_improvement`;
- :func:`interquartile_mean`: the mean of the middle half (the IQM);
- :func:`performance_profile`: the fraction of cases whose ratio is at most each tau.

Failed runs enter as NaN: the statistics here skip them (``nanmedian``), as the leaderboards' medians
of the runs that reached a steady part do.
"""

from __future__ import annotations

import math
import warnings
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

RESAMPLES = 2000  #: bootstrap resamples unless told otherwise
CONFIDENCE = 0.95  #: the interval's confidence unless told otherwise


@dataclass(frozen=True)
class Interval:
    """A statistic's value on the cases and its bootstrap confidence interval."""

    value: float
    low: float
    high: float
    confidence: float = CONFIDENCE
    resamples: int = RESAMPLES

    def excludes(self, x: float) -> bool:
        """Whether ``x`` is outside the interval: the evidence says the value differs from it."""
        return not (self.low <= x <= self.high)


def row_error(row: dict) -> float:
    """A row's ``rms_e13`` where its run ended ok with a finite one, else NaN (a failed run, or
    one with no steady part): what the statistics here are given."""
    value = (row.get("metrics") or {}).get("rms_e13") if row.get("status") == "ok" else None
    return float(value) if value is not None and math.isfinite(value) else math.nan


def nanmedian(values, axis: int = -1):
    """``np.nanmedian`` without its warning on all-NaN slices (a resample of failed runs only:
    NaN, which the intervals leave out)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(values, axis=axis)


def seed_of(*names) -> int:
    """A seed of a comparison's own from its names (CRC-32 of them, joined by ``/``)."""
    return zlib.crc32("/".join(str(n) for n in names).encode())


def _resamples(sizes: list[int], resamples: int, rng: np.random.Generator):
    """Two-stage resamples of cases grouped by ``sizes`` (laid out group after group): an array
    (resamples, cases) of indices where every group has as many cases, else a list of one index
    array per resample (their lengths then differ)."""
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    groups = len(sizes)
    if len(set(sizes)) == 1:  # every trajectory with as many cases: one draw for all
        size = sizes[0]
        picked = rng.integers(0, groups, (resamples, groups))
        within = rng.integers(0, size, (resamples, groups, size))
        return (offsets[picked][..., None] + within).reshape(resamples, groups * size)
    out = []
    for _ in range(resamples):
        picked = rng.integers(0, groups, groups)
        out.append(np.concatenate([offsets[g] + rng.integers(0, sizes[g], sizes[g]) for g in picked]))
    return out


def bootstrap(groups: Sequence[Sequence[float]], statistic: Callable[..., np.ndarray],
              resamples: int = RESAMPLES, seed: int = 0, confidence: float = CONFIDENCE) -> Interval:
    """``statistic`` of every case of ``groups`` (one group per trajectory), with its two-stage
    percentile interval (module docstring). ``statistic(values, axis)`` reduces along ``axis``
    (``np.nanmedian``, :func:`interquartile_mean`); it is given every resample at once."""
    parts = [np.asarray(g, float) for g in groups if len(g)]
    flat = np.concatenate(parts) if parts else np.zeros(0)
    return _interval([len(p) for p in parts], lambda idx: statistic(flat[idx], axis=-1), resamples, seed,
                     confidence)


def paired_bootstrap(groups_a: Sequence[Sequence[float]], groups_b: Sequence[Sequence[float]],
                     statistic: Callable[[np.ndarray, np.ndarray], np.ndarray], resamples: int = RESAMPLES,
                     seed: int = 0, confidence: float = CONFIDENCE) -> Interval:
    """:func:`bootstrap` of ``statistic(a, b)`` of paired values, A's and B's on the same cases
    group by group (rows: resamples): each resample draws the pairs together."""
    a = [np.asarray(g, float) for g in groups_a]
    b = [np.asarray(g, float) for g in groups_b]
    if [len(g) for g in a] != [len(g) for g in b]:
        raise ValueError("paired groups must have the same sizes")
    keep = [i for i, g in enumerate(a) if len(g)]
    flat_a = np.concatenate([a[i] for i in keep])
    flat_b = np.concatenate([b[i] for i in keep])
    return _interval([len(a[i]) for i in keep], lambda idx: statistic(flat_a[idx], flat_b[idx]), resamples,
                     seed, confidence)


def _interval(sizes: list[int], of: Callable[[np.ndarray], np.ndarray], resamples: int, seed: int,
              confidence: float) -> Interval:
    if not sizes:
        raise ValueError("no cases to bootstrap")
    if not (0 < confidence < 1) or resamples < 1:
        raise ValueError(f"confidence must be in (0, 1) and resamples >= 1, got {confidence!r}, "
                         f"{resamples!r}")
    value = float(np.asarray(of(np.arange(sum(sizes))[None]))[0])
    drawn = _resamples(sizes, resamples, np.random.default_rng(seed))
    if isinstance(drawn, list):
        draws = np.array([np.asarray(of(idx[None]))[0] for idx in drawn], float)
    else:
        draws = np.asarray(of(drawn), float)
    alpha = (1.0 - confidence) / 2.0
    finite = draws[np.isfinite(draws)] if np.isnan(draws).any() else draws
    if not len(finite):
        return Interval(value, float("nan"), float("nan"), confidence, resamples)
    low, high = np.quantile(finite, [alpha, 1.0 - alpha])
    return Interval(value, float(low), float(high), confidence, resamples)


def median_ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The median of A's values over the median of B's, per row, failed runs (NaN) left out (the
    leaderboards' ratio)."""
    return nanmedian(a) / nanmedian(b)


def probability_of_improvement(a, b):
    """For paired errors ``a``, ``b`` (lower is better; rows: resamples), the fraction of pairs
    where A beats B, ties counting a half (a failed run, NaN, loses to any that did not fail)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = np.where(np.isnan(a), np.inf, a), np.where(np.isnan(b), np.inf, b)
    return np.mean((a < b) + 0.5 * (a == b), axis=-1)


def interquartile_mean(values, axis: int = -1):
    """The mean of the middle half of ``values`` along ``axis``: a quarter cut from each end (its
    floor), as ``scipy.stats.trim_mean(values, 0.25)``."""
    x = np.sort(np.asarray(values, float), axis=axis)
    n = x.shape[axis]
    cut = int(0.25 * n)
    return np.take(x, np.arange(cut, n - cut), axis=axis).mean(axis=axis)


def performance_profile(ratios, taus) -> np.ndarray:
    """For each tau of ``taus``, the fraction of ``ratios`` at most tau (one curve of a
    performance profile: a controller's error over the baseline's, case by case)."""
    r = np.sort(np.asarray(ratios, float))
    return np.searchsorted(r, np.asarray(taus, float), side="right") / len(r)
