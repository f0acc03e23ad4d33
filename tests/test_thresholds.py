"""``python -m bench check-thresholds``, what a user's CI runs: every case with thresholds, a line
per violation, exit 1 when any. Held here on a few real runs and on thresholds made to fail; the
whole matrix runs in .ci/run (and tests/test_ci_matrix.py)."""

from __future__ import annotations

import copy

import pytest

import bench.thresholds as thresholds
from bench.cli import main
from bench.thresholds import row_violations, threshold_cases, threshold_rows
from flatloops.runner.rows import lost_row

FEW = [{"system": "arm", "controller": "flatness", "scenario": "nominal", "trajectory": n, "seed": 0,
        "duration": 10.0} for n in (1, 3)]


@pytest.fixture(scope="module")
def rows():
    return threshold_rows(FEW, jobs=1)


def test_the_cases_are_each_trajectory_s_nominal_run_and_the_ci_matrix():
    cases = threshold_cases(["arm", "rov"])
    nominal = [c for c in cases if (c["controller"], c["scenario"]) == ("flatness", "nominal")
               and c["trajectory"] != thresholds.CI_MATRIX[c["system"]][0]]
    assert len(nominal) == 2 * 7  # (the CI trajectory's nominal case is in both lists)
    assert {c["duration"] for c in cases if c["system"] == "rov"} == {16.0, 30.0}  # matrix, default
    assert len(threshold_cases()) == 7 * 8 + len(thresholds.ci_cases())


def test_healthy_rows_pass_and_each_kind_of_breach_is_one_line(rows):
    case, row = FEW[1], rows[1]
    assert row_violations(case, row) == [] and row_violations(FEW[0], rows[0]) == []
    limit = thresholds.thresholds_for("arm", 3)["rms_e13"][1]
    worse = copy.deepcopy(row)
    worse["metrics"]["rms_e13"] = 1.01 * limit
    (line,) = row_violations(case, worse)
    assert "rms_e13" in line and "exceeds" in line
    faster = copy.deepcopy(row)
    faster["metrics"]["settling_time"] = 0.5 * row["metrics"]["settling_time"]
    (line,) = row_violations(case, faster)
    assert "settling_time" in line and "below" in line
    (line,) = row_violations(case, lost_row(case, "crashed", 0.2, 1.0, None, -11))
    assert "run crashed" in line and "SIGSEGV" in line


def test_the_command_exits_1_with_a_line_per_violation_and_0_when_all_hold(monkeypatch, capsys):
    monkeypatch.setattr(thresholds, "threshold_cases", lambda systems: FEW)
    assert main(["check-thresholds", "--systems", "arm", "--jobs", "2"]) == 0
    assert "all 2 cases within their CI thresholds" in capsys.readouterr().out
    table = copy.deepcopy(thresholds.load_thresholds())
    table["systems"]["arm"]["3"]["max_e13"]["limit"] *= 0.4  # below the measured value (limits are 2x it)
    monkeypatch.setattr(thresholds, "load_thresholds", lambda: table)
    assert main(["check-thresholds", "--systems", "arm", "--jobs", "1"]) == 1
    captured = capsys.readouterr()
    failed = [line for line in captured.err.splitlines() if line.startswith("check FAILED")]
    assert len(failed) == 1 and "arm trajectory 3: max_e13" in failed[0]
    assert "1 violations in 2 cases" in captured.out


def test_every_limit_is_its_measured_value_times_the_files_margin():
    """No threshold was loosened by hand: each limit is the value measured beside it times the
    margin the file declares (to 1 %: the stored figures are rounded to three or four digits)."""
    table = thresholds.load_thresholds()
    margins = table["margins"]
    entries = [(f"{s}/{tr}", e) for s, per in table["systems"].items() for tr, e in per.items()]
    entries += [(f"{s}/{key}", e) for s, ci in table["ci_matrix"].items() for key, e in ci["cases"].items()]
    off = []
    for where, entry in entries:
        for name, value in entry.items():
            if name == "status":
                continue
            bounds = [("limit", "upper")] + ([("lower", "lower")] if "lower" in margins[name] else [])
            for field, margin in bounds:
                expected = value["measured"] * margins[name][margin]
                if not abs(value[field] - expected) <= 0.01 * expected:
                    off.append((where, name, field, value))
    assert len(entries) > 600 and off == []
