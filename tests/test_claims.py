"""The claims page: the gain condition against its closed form (quick), and the whole page
regenerated equal to the committed one (the experiments: pytest -m ci)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench import claims


def test_v_is_non_increasing_exactly_where_the_gain_condition_holds():
    """V' = -e1.K1 e1 + e1.e2 - e2.K2 e2 on the arm (R = I) is negative definite iff 4 k1 k2 > 1
    (the closed form of DESIGN.md): the runs' V is non-increasing on those gains and rises on the
    others, while the error still falls."""
    for k1, k2, product, monotone, rise, final in claims.gain_condition():
        assert product == pytest.approx(4 * k1 * k2)
        assert monotone == (product > 1), (k1, k2, rise)
        assert (rise == 0) == monotone
        assert final < 0.05  # e2 decays on its own and e1 follows: the loop converges regardless


@pytest.mark.ci  # the experiments take about three minutes: .ci/run
def test_the_claims_page_is_what_the_experiments_give_now():
    root = Path(__file__).parent.parent  # the checkout: its committed rows and its page
    assert claims.page(root) == (root / "docs" / "claims.md").read_text(), \
        "docs/claims.md is stale: python -m bench claims"
