"""The CI matrix (every controller x scenario on one trajectory per system, bench/thresholds.py)
run whole: held to its thresholds through the code of ``python -m bench check-thresholds``, and
its metrics bitwise the stored ones. Marked ci: too slow for the README's quick command (about
3 minutes on 2 cores); .ci/run runs it (``pytest -m ci``) beside ``python -m bench
check-thresholds``. The thresholds' own logic is tested in the quick tier (test_thresholds.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench.thresholds import ci_cases, row_violations, threshold_rows
from flatloops.runner.rows import case_key

pytestmark = pytest.mark.ci


@pytest.fixture(scope="module")
def ci_matrix_rows():
    """Every CI case and its row, on the suite's batched path (rows bitwise those of single runs
    but for wall_time, tested in test_batch.py) on both cores, as check-thresholds runs them."""
    cases = ci_cases()
    return list(zip(cases, threshold_rows(cases, jobs=2), strict=True))


def test_ci_matrix_meets_its_thresholds(ci_matrix_rows):
    failed = []
    for case, row in ci_matrix_rows:
        assert row["status"] in ("ok", "diverged", "stopped"), case
        failed += row_violations(case, row)
    assert failed == []


def test_auv_nmpc_tracks_trajectory_3_below_1e_5_m(ci_matrix_rows):
    """The AUV's MPC on its CI row (trajectory 3, 20 s: the steady part t >= 15 s)."""
    (row,) = [r for c, r in ci_matrix_rows if case_key(c) == "auv/mpc/nominal/3/0"]
    assert row["status"] == "ok" and row["metrics"]["rms_e13"] < 1e-5


def test_ci_matrix_metrics_are_bitwise_the_stored_ones_under_their_versions(ci_matrix_rows):
    """The built-in controllers give the stored metrics of the CI matrix (stored first before the
    controller interface, whose rewrite they proved bitwise equal, and again under the locked
    test environment): bitwise under the versions the file names, to 1e-9 relative (round-off of
    another mujoco, pin, numpy or Python) under any others."""
    from flatloops.util.provenance import provenance

    stored = json.loads((Path(__file__).parent / "data" / "ci_matrix_figures.json").read_text())
    fresh = {case_key(row): row["metrics"] for _, row in ci_matrix_rows
             if not row["system"].startswith("flex")}  # the elastic arm came after
    assert stored["rows"].keys() <= fresh.keys()  # (the robust controllers and bias came after)
    same_versions = all(provenance()[name] == version for name, version in stored["versions"].items())
    changed = []
    for key, metrics in stored["rows"].items():
        mine = {name: fresh[key][name] for name in metrics}  # (metrics were added since)
        if same_versions:
            ok = mine == metrics
        else:
            ok = all(mine[name] == pytest.approx(value, rel=1e-9) if isinstance(value, (float, list))
                     else mine[name] == value for name, value in metrics.items())
        if not ok:
            changed.append(key)
    assert changed == [], f"versions {'as stored' if same_versions else 'other than stored'}"


