r"""A paired comparison of two controllers over the same cases: what ``python -m bench compare A B``
prints and :func:`flatloops.runner.evaluation.compare` returns.

The cases are paired by (system, scenario, trajectory, seed, estimator). Over the pairs:

- the **median of the per-case ratios** A's rms e13 / B's, with its 95 % interval (the two-stage
  bootstrap of :mod:`flatloops.runner.statistics`, over the trajectories and their cases; a case
  where only A failed counts as an infinite ratio, only B as 0, both: left out);
- the **probability that A beats B** on a case drawn at random (a failure loses), with its interval;
- the **Wilcoxon signed-rank test** of the paired errors where both finished (``scipy.stats.wilcoxon``,
  two-sided: SciPy's, the reference implementation of the exact and normal distributions with
  ties; the ``analysis`` extra);
- a **verdict**: A (or B) is better where the ratio's interval excludes 1 on its side and the
  test's p-value is below 0.05; "no evidence of a difference" otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.runner.statistics import (
    Interval,
    bootstrap,
    nanmedian,
    paired_bootstrap,
    probability_of_improvement,
    row_error,
    seed_of,
)

LEVEL = 0.05  #: the test's level for a verdict


@dataclass(frozen=True)
class Comparison:
    """A's cases against B's (module docstring)."""

    a: str
    b: str
    cases: int  #: the pairs compared
    failures_a: int
    failures_b: int
    ratio: Interval  #: the median of A / B over the cases (below 1: A better)
    improvement: Interval  #: the probability that A's error is below B's on a random case
    p_value: float | None  #: Wilcoxon signed-rank, two-sided, over the pairs both finished (None: none)
    verdict: str

    def lines(self) -> list[str]:
        """What the command line prints of it."""
        r, w = self.ratio, self.improvement
        p = "n/a" if self.p_value is None else f"{self.p_value:.3g}"
        return [f"  cases: {self.cases} (failed: {self.a} {self.failures_a}, {self.b} {self.failures_b})",
                f"  median of {self.a} / {self.b} per case: {r.value:.3g} [{r.low:.3g}, {r.high:.3g}] "
                f"(95 %, {r.resamples} resamples)",
                f"  P({self.a} beats {self.b}): {w.value:.3g} [{w.low:.3g}, {w.high:.3g}]",
                f"  Wilcoxon signed-rank p = {p}",
                f"  {self.verdict}"]


def _key(row: dict) -> tuple:
    return (row["system"], row["scenario"], row["trajectory"], row["seed"], row.get("estimator"))


def compare_rows(rows_a: list[dict], rows_b: list[dict], a: str, b: str) -> Comparison:
    """The :class:`Comparison` of the rows of A and of B, paired case by case."""
    mine, theirs = {_key(r): r for r in rows_a}, {_key(r): r for r in rows_b}
    shared = sorted(set(mine) & set(theirs), key=lambda k: (k[0], k[1], k[2], k[3], str(k[4])))
    if not shared:
        raise InvalidParameter(f"{a!r} and {b!r} share no case to compare")
    ea = np.array([row_error(mine[k]) for k in shared])
    eb = np.array([row_error(theirs[k]) for k in shared])
    groups = sorted({k[:3] for k in shared})  # (system, scenario, trajectory): a trajectory's cases
    where = {g: [i for i, k in enumerate(shared) if k[:3] == g] for g in groups}
    with np.errstate(divide="ignore", invalid="ignore"):
        per_case = np.where(np.isnan(ea) & np.isnan(eb), np.nan,
                            np.where(np.isnan(ea), np.inf, np.where(np.isnan(eb), 0.0, ea / eb)))
    ratio = bootstrap([per_case[where[g]] for g in groups], nanmedian, seed=seed_of(a, b, "ratio"))
    improvement = paired_bootstrap([ea[where[g]] for g in groups], [eb[where[g]] for g in groups],
                                   probability_of_improvement, seed=seed_of(a, b, "improvement"))
    both = ~np.isnan(ea) & ~np.isnan(eb)
    p_value = wilcoxon(ea[both], eb[both]) if both.any() else None
    if p_value is not None and p_value < LEVEL and ratio.high < 1:
        verdict = f"{a} is better than {b} (its error lower on most cases; the evidence: p < {LEVEL:g})"
    elif p_value is not None and p_value < LEVEL and ratio.low > 1:
        verdict = f"{b} is better than {a} (its error lower on most cases; the evidence: p < {LEVEL:g})"
    else:
        verdict = f"no evidence of a difference between {a} and {b}"
    return Comparison(a, b, len(shared), int(np.isnan(ea).sum()), int(np.isnan(eb).sum()), ratio, improvement,
                      p_value, verdict)


def wilcoxon(a: np.ndarray, b: np.ndarray) -> float:
    """The two-sided p-value of the Wilcoxon signed-rank test of the paired ``a``, ``b``
    (``scipy.stats.wilcoxon``); 1 where every pair is equal (no difference to rank)."""
    try:
        from scipy.stats import wilcoxon as scipy_wilcoxon
    except ImportError:
        raise InvalidParameter("comparing needs SciPy (its Wilcoxon test): "
                               "pip install \"flatloops[analysis]\"") from None
    if np.all(a == b):
        return 1.0
    return float(scipy_wilcoxon(a, b).pvalue)
