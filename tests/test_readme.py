"""The README cannot rot: its commands, example output and tables are what the code does."""

from __future__ import annotations

import re

import pytest

from bench.table import markdown_table
from conftest import REPO, run_bench

README = (REPO / "README.md").read_text()
MAIN_COMMAND = "pip install . && python -m bench arm --traj 3"
TEST_COMMAND = 'pip install -c constraints-test.txt ".[test]" && pytest'


def between(marker: str) -> str:
    match = re.search(rf"<!-- {marker} -->\n(.*?)<!-- /{marker} -->", README, re.S)
    assert match, f"README lost its {marker} block"
    return match.group(1)


def test_readme_gives_the_two_commands_and_ci_runs_the_test_command():
    blocks = re.findall(r"```console\n(.*?)```", README, re.S)
    assert MAIN_COMMAND in [b.strip() for b in blocks]
    assert TEST_COMMAND in [b.strip() for b in blocks]
    ci = (REPO / ".ci" / "run").read_text()
    assert TEST_COMMAND in [line.strip() for line in ci.splitlines()]


def _rows(text: str) -> dict[str, str]:
    return {line[:45].strip(): line[45:].strip() for line in text.splitlines() if line.startswith("  ")}


def test_example_output_is_what_the_command_prints(tmp_path):
    block = between("readme-example").strip().removeprefix("```console\n").removesuffix("```").strip()
    command, *shown = block.splitlines()
    assert command == "$ python -m bench arm --traj 3"
    proc = run_bench(*command.split()[4:], cwd=tmp_path)  # after "$ python -m bench"
    assert proc.returncode == 0, proc.stderr
    printed = proc.stdout.strip().splitlines()
    assert len(printed) == len(shown)
    for got, want in zip(printed, shown, strict=True):
        if want.lstrip().startswith(("wall time", "controller step")):
            continue  # machine dependent
        if want.startswith("  "):
            label_w, value_w = want[:45].strip(), want[45:].strip()
            label_g, value_g = got[:45].strip(), got[45:].strip()
            assert label_g == label_w
            if value_w in ("yes", "no"):
                assert value_g == value_w
            else:
                assert float(value_g) == pytest.approx(float(value_w), rel=1e-4, abs=1e-12)
        else:
            assert got == want


def test_metrics_tables_are_what_bench_table_prints(nominal_arm_runs, nominal_auv_runs, nominal_robot_runs):
    by_system = {"arm": nominal_arm_runs, "auv": nominal_auv_runs}
    for name in ("ur5", "panda"):
        by_system[name] = {n: r for (robot, n), r in nominal_robot_runs.items() if robot == name}
    for system, runs in by_system.items():
        metrics = {n: result.metrics for n, result in runs.items()}
        assert between(f"table:{system}").strip() == markdown_table(system, metrics)


@pytest.mark.parametrize("system", ["arm", "auv", "ur5", "rov"])
def test_trajectory_lists_match_the_code(tmp_path, system):
    listed = run_bench(system, "--list", cwd=tmp_path).stdout.splitlines()[1:]
    rows = {line.split()[0]: line.strip()[3:].strip() for line in listed}
    block = between(f"trajectories:{'robots' if system == 'ur5' else system}")
    for number, purpose in rows.items():
        assert f"| {number} | {purpose} |" in block


SUITE = REPO / "docs" / "suite" / "results.jsonl"


SUITE_ROBOTS = REPO / "docs" / "suite-robots" / "results.jsonl"
SUITE_FLEX = REPO / "docs" / "suite-flex" / "results.jsonl"
SUITE_MPC = REPO / "docs" / "suite-mpc" / "results.jsonl"
SUITE_ROV = REPO / "docs" / "suite-rov" / "results.jsonl"


@pytest.mark.parametrize("marker, results, size", [("leaderboard", SUITE, 1080),
                                                   ("leaderboard:robots", SUITE_ROBOTS, 1152),
                                                   ("leaderboard:flex", SUITE_FLEX, 1008),
                                                   ("leaderboard:mpc", SUITE_MPC, 864),
                                                   ("leaderboard:rov", SUITE_ROV, 560)])
def test_readme_leaderboard_is_the_suites_leaderboard_of_the_committed_rows(marker, results, size):
    from bench.leaderboard import leaderboard
    from bench.suite import board_text, read_rows

    rows = read_rows(results)
    assert len(rows) == size  # the matrix, complete
    assert all(row["compute"]["steps"] > 0 for row in rows)  # every row says what it cost
    assert between(marker).strip() == leaderboard(rows).strip()
    assert (results.parent / "leaderboard.md").read_text() == board_text(rows)  # what the suite writes


@pytest.mark.parametrize("marker, suites", [("ratios", (SUITE, SUITE_ROBOTS, SUITE_FLEX)),
                                            ("ratios:mpc", (SUITE_MPC,)),
                                            ("ratios:rov", (SUITE_ROV,))])
def test_readme_ratio_and_compute_tables_are_those_of_the_committed_rows(marker, suites):
    from bench.leaderboard import compute_table, ratio_table
    from bench.suite import read_rows

    rows = [r for path in suites for r in read_rows(path)]
    assert between(marker).strip() == ratio_table(rows).strip()
    compute = marker.replace("ratios", "compute")
    assert between(compute).strip() == compute_table(rows).strip()


@pytest.mark.parametrize("key", ["arm/flatness/mismatch/3/0", "arm/pd/noise/2/1", "arm/ctc/slow/7/0",
                                 "auv/backstepping/disturbance/5/0", "ur5/pd/saturation/8/0",
                                 "panda/flatness/mismatch/4/0", "flexarm/flatness/nominal/3/0",
                                 "flexarm-stiff/flat-ff-pd/noise/5/1", "arm/adaptive/mismatch/4/0",
                                 "auv/flatness-dob/bias/3/0", "ur5/smc/noise/6/2",
                                 "flexarm-stiff/flatness-i/disturbance/2/0", "arm/mpc/noise/5/2"])
def test_committed_suite_rows_are_current(key):
    """Rerun a few committed rows: the same metrics as the code gives now (to 1e-9 relative, so
    that another CPU's last-bit differences in vectorised math do not count as stale)."""
    from bench.suite import read_rows
    from flatloops.evaluation import case_key, run_row

    results = (SUITE_MPC if "/mpc/" in key else SUITE if key.startswith(("arm", "auv"))
               else SUITE_FLEX if key.startswith("flexarm") else SUITE_ROBOTS)
    (row,) = [r for r in read_rows(results) if case_key(r) == key]
    case = {k: row[k] for k in ("system", "controller", "scenario", "trajectory", "seed")}
    fresh = run_row(case, None, None)["metrics"]
    assert fresh.keys() == row["metrics"].keys()
    for name, value in row["metrics"].items():
        if isinstance(value, (float, list)):
            assert fresh[name] == pytest.approx(value, rel=1e-9), name
        else:
            assert fresh[name] == value, name
