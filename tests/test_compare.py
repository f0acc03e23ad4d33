"""``compare``: a known effect found, equal controllers told apart by nothing, the Wilcoxon figure
SciPy's on the same pairs, and the command line on committed rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import run_bench
from flatloops.errors import InvalidParameter
from flatloops.runner.comparison import compare_rows

wilcoxon = pytest.importorskip("scipy.stats").wilcoxon  # the analysis and test extras' (not the floors')


def _rows(controller: str, errors) -> list[dict]:
    return [{"system": "arm", "controller": controller, "scenario": "noise", "trajectory": t + 1, "seed": s,
             "status": "ok" if e is not None else "diverged", "metrics": {"rms_e13": e}}
            for t, row in enumerate(errors) for s, e in enumerate(row)]


def test_a_known_effect_is_found_and_equal_controllers_are_not_told_apart():
    rng = np.random.default_rng(0)
    b = rng.lognormal(-4, 1, size=(8, 3))
    a = 0.7 * b * rng.lognormal(0, 0.1, size=(8, 3))  # 30 % better, case by case, with noise
    found = compare_rows(_rows("mine", a), _rows("flatness", b), "mine", "flatness")
    assert found.verdict.startswith("mine is better than flatness")
    assert found.ratio.value == pytest.approx(0.7, rel=0.1) and found.ratio.high < 1
    assert found.p_value == wilcoxon(a.ravel(), b.ravel()).pvalue  # SciPy's on the same pairs
    assert found.improvement.value > 0.9
    same = compare_rows(_rows("ctc", b), _rows("flatness", b), "ctc", "flatness")
    assert same.verdict == "no evidence of a difference between ctc and flatness" and same.p_value == 1.0
    noisy = compare_rows(_rows("pd", b * rng.lognormal(0, 0.3, size=(8, 3))), _rows("flatness", b), "pd",
                         "flatness")
    assert noisy.verdict.startswith("no evidence") or noisy.p_value < 0.05  # honest either way
    # failures: a run that diverged loses its case, and the pairs the test ranks are those both finished
    failing = a.astype(object)
    failing[0, :] = None
    worse = compare_rows(_rows("mine", failing), _rows("flatness", b), "mine", "flatness")
    assert worse.failures_a == 3 and worse.improvement.value < found.improvement.value
    assert worse.p_value == wilcoxon(a[1:].ravel(), b[1:].ravel()).pvalue
    with pytest.raises(InvalidParameter, match="share no case"):
        compare_rows(_rows("mine", a), [], "mine", "flatness")


def test_compare_on_the_committed_rows_from_the_command_line(tmp_path):
    suite = Path(__file__).parent.parent / "results" / "suite"
    proc = run_bench("compare", "smc", "flatness", "--results", str(suite), "--systems", "arm",
                     "--scenarios", "nominal,noise,mismatch", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "smc is better than flatness" in proc.stdout and "cases: 40" in proc.stdout
    same = run_bench("compare", "flatness", "flatness", cwd=tmp_path)
    assert same.returncode == 2 and "are the same controller" in same.stderr
    assert "Traceback" not in same.stderr


def test_evaluate_s_compare_runs_both_on_the_same_cases():
    from flatloops.runner.evaluation import compare

    found = compare("ctc", "flatness", "arm", trajectories=[1, 2, 3, 4], duration=4.0)
    assert list(found) == ["arm"] and found["arm"].cases == 4
    assert found["arm"].verdict == "no evidence of a difference between ctc and flatness"
