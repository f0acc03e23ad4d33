"""What a controller author meets in the first hour, each trap closed (issue 18): one label per
controller, one scenario syntax, evaluate as the command line, the batched path never silently
different, failures at t = 0, "never settled" apart from "not given", --debug, pipes, plot."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import REPO, run_bench
from flatloops.errors import FlatloopsError, InvalidParameter

CONTROLLERS = textwrap.dedent('''
    import numpy as np
    from flatloops.controllers import Controller


    def inertia(setup):
        """The model's diagonal inertia at the reference's start [kg m^2], per axis."""
        p0 = setup.reference_start.p
        return np.diag(np.linalg.inv(setup.model.input_gain(p0, np.zeros_like(p0)))).copy()


    class PDPlus(Controller):
        """A PD in joint space whose step is elementwise and returns a bare array."""
        name = "pdplus"
        columns = True
        column_constants = ("d",)

        def __init__(self, setup):
            super().__init__(setup)
            self.d = inertia(setup)

        def step(self, t, x13, x46, ref):
            return self.d * (ref.a - 100.0 * (x13 - ref.p) - 25.0 * (x46 - ref.v))


    class NotElementwise(PDPlus):
        """Declares columns, but its norm mixes the copies of a batch."""
        name = "normy"
        columns = True

        def step(self, t, x13, x46, ref):
            e = x13 - ref.p
            return self.d * (ref.a - 100.0 * e / (1.0 + np.linalg.norm(e)) - 25.0 * (x46 - ref.v))


    class Boom(Controller):
        def step(self, t, x13, x46, ref):
            return self.missing


    class Plain:
        """Not a Controller subclass: a factory whose result has step() is enough."""
        def __init__(self, setup):
            self.d = inertia(setup)

        def step(self, t, x13, x46, ref):
            return self.d * (ref.a - 100.0 * (x13 - ref.p) - 25.0 * (x46 - ref.v))
''')

@pytest.fixture
def folder(tmp_path, monkeypatch):
    (tmp_path / "authored.py").write_text(CONTROLLERS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _rows(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_a_class_name_labels_its_rows_in_the_suite_the_sweep_the_run_and_evaluate(folder):
    from flatloops.runner.evaluation import evaluate

    suite = run_bench("suite", "--systems", "arm", "--controllers", "authored:PDPlus", "--scenarios",
                      "nominal", "--trajs", "3", "--duration", "3.5", "--out", "s", cwd=folder)
    assert suite.returncode == 0, suite.stderr
    (row,) = _rows(folder / "s" / "results.jsonl")
    assert row["controller"] == "pdplus" and row["controller_source"] == "authored:PDPlus"
    sweep = run_bench("sweep", "--controllers", "authored:PDPlus", "--grid", "k1=5", "--duration", "3.5",
                      "--out", "w", cwd=folder)
    assert sweep.returncode == 0, sweep.stderr
    assert {r["controller"] for r in _rows(folder / "w" / "results.jsonl")} == {"pdplus"}
    single = run_bench("arm", "--traj", "3", "--duration", "3.5", "--controller", "authored:PDPlus",
                       "--no-record", cwd=folder)
    assert single.returncode == 0, single.stderr
    assert "controller pdplus," in single.stdout
    assert json.loads((folder / "runs" / "arm-traj3-pdplus-nominal-d3.5s.json").read_text())["settings"][
        "controller"] == "pdplus"
    from authored import PDPlus

    (mine,) = evaluate(PDPlus, trajectories=[3], duration=3.5)
    assert mine["controller"] == "pdplus" and mine["metrics"] == row["metrics"]  # the rows join


def test_the_same_controller_twice_and_a_builtin_name_are_refused(folder):
    twice = run_bench("suite", "--controllers", "authored:PDPlus,authored.PDPlus", cwd=folder)
    assert twice.returncode in (2,)
    folder.joinpath("clash.py").write_text("from flatloops.controllers import Controller\n"
                                           "class C(Controller):\n    name = 'flatness'\n"
                                           "    def step(self, t, x13, x46, ref):\n        return 0 * x13\n")
    clash = run_bench("arm", "--traj", "3", "--controller", "clash:C", cwd=folder)
    assert clash.returncode == 2 and "the name of a built-in" in clash.stderr
    assert "Traceback" not in clash.stderr


def test_one_scenario_syntax_everywhere(folder):
    from flatloops.envs.tracking import TrackingEnv
    from flatloops.runner.evaluation import evaluate

    listed = run_bench("arm", "--traj", "3", "--scenario", "mismatch,noise", cwd=folder)
    assert listed.returncode == 2 and "compose scenarios with '+' ('mismatch+noise')" in listed.stderr
    with pytest.raises(InvalidParameter, match="compose scenarios with '[+]'"):
        TrackingEnv("arm", scenario="mismatch,noise")
    composed = run_bench("arm", "--traj", "3", "--scenario", "mismatch+noise", "--duration", "0.5",
                         "--no-record", cwd=folder)
    assert composed.returncode == 0, composed.stderr
    rows = evaluate("flatness", trajectories=[3], scenarios="nominal,mismatch+noise", duration=0.5)
    assert [r["scenario"] for r in rows] == ["nominal", "mismatch+noise"]
    assert evaluate("flatness", trajectories=[3], scenarios=["mismatch+noise"], duration=0.5)[0]["metrics"] \
        == rows[1]["metrics"]
    suite = run_bench("suite", "--systems", "arm", "--controllers", "pd", "--scenarios",
                      "mismatch,noise+slow", "--seeds", "1",
                      "--trajs", "3", "--duration", "0.5", "--out", "s", cwd=folder)
    assert suite.returncode == 0, suite.stderr
    assert sorted(r["scenario"] for r in _rows(folder / "s" / "results.jsonl")) == ["mismatch", "noise+slow"]


def test_evaluate_takes_what_a_single_run_takes_and_refuses_what_the_cli_refuses(folder):
    from flatloops.runner.case import run_case
    from flatloops.runner.evaluation import evaluate

    (row,) = evaluate("flatness", trajectories=[3], duration=3.5, k1=3, k2=[10, 12, 14], rate=500)
    result = run_case("arm", 3, 3.5, 500, 3, [10, 12, 14])
    assert row["metrics"] == result.metrics.as_dict()
    assert row["settings"] == {"k1": [3.0], "k2": [10.0, 12.0, 14.0], "rate": 500}
    two = evaluate("flatness", trajectories=[1, 2, 3, 4], scenarios="nominal,noise", seeds=2, duration=0.5,
                   jobs=2)
    one = evaluate("flatness", trajectories=[1, 2, 3, 4], scenarios="nominal,noise", seeds=2, duration=0.5)
    assert [(r["trajectory"], r["scenario"], r["seed"], r["metrics"]) for r in two] == \
        [(r["trajectory"], r["scenario"], r["seed"], r["metrics"]) for r in one]
    for bad, message in [({"params": {"k0": 1.0}}, "no controller given has parameter 'k0'"),
                         ({"k1": [1, 2]}, "k1 needs 3 entries"), ({"k2": -1}, "k2"), ({"rate": 0}, "rate"),
                         ({"jobs": 0}, "jobs"), ({"scenarios": "slow", "rate": 500}, "conflicts"),
                         ({"scenarios": "mismatch noise"}, "unknown scenario")]:
        with pytest.raises(FlatloopsError, match=message):
            evaluate("flatness", trajectories=[3], **bad)


def test_a_bare_array_columns_law_is_vectorised_and_a_non_elementwise_one_is_caught(folder):
    from authored import NotElementwise, PDPlus

    from flatloops.controllers.vectorised import ColumnsMismatch
    from flatloops.runner.batch_rows import simulate_started
    from flatloops.runner.case import run_case, start_case

    def batch(cls, trajectories):
        counts: dict = {}
        runs = simulate_started([start_case("arm", n, 0.5, controller=cls) for n in trajectories],
                                counts=counts)
        return runs, counts

    runs, counts = batch(PDPlus, [1, 2, 3, 4])
    assert counts == {"vectorised": 501}  # every instant in one call, none copy by copy
    for n, run in zip([1, 2, 3, 4], runs, strict=True):
        np.testing.assert_array_equal(run.u, run_case("arm", n, 0.5, controller=PDPlus).run.u)
    runs, _ = batch(NotElementwise, [1, 2, 3, 4])  # it runs, but its copies mix: caught below
    assert not np.array_equal(runs[0].u, run_case("arm", 1, 0.5, controller=NotElementwise).run.u)
    folder.joinpath("broken.py").write_text(CONTROLLERS.replace("100.0 * e / (1.0 + np.linalg.norm(e))",
                                                                "100.0 * (np.eye(3) @ e).T"))
    from broken import NotElementwise as Broken

    with pytest.raises(ColumnsMismatch, match="declares columns = True"):
        batch(Broken, [1, 2, 3, 4])


def test_check_controller_runs_the_batched_path_against_single_runs(folder):
    from flatloops.testing import check_controller

    report = check_controller("authored:NotElementwise", ["arm"])
    assert not report.ok
    assert any("batched" in p and "differ" in p for p in report.problems), report.problems
    assert check_controller("authored:PDPlus", ["arm"]).ok
    assert check_controller("authored:Plain", ["arm"]).ok  # looped: equal by construction, and checked


def test_a_controller_raising_at_t0_is_one_line_and_exit_3_and_debug_shows_the_traceback(folder):
    proc = run_bench("arm", "--traj", "3", "--controller", "authored:Boom", "--no-record", cwd=folder)
    assert proc.returncode == 3
    assert "Traceback" not in proc.stderr
    assert ("bench: run failed: controller failed at t = 0.0000 s: 'authored:Boom' raised AttributeError"
            in proc.stderr)
    data = json.loads((folder / "runs" / "arm-traj3-authored-Boom-nominal.json").read_text())
    assert data["status"] == "failed" and data["metrics"]["settling_time"] is None
    assert data["metrics"]["settled"] is None and data["metrics"]["duration"] == 0.0
    debug = run_bench("arm", "--traj", "3", "--controller", "authored:Boom", "--no-record", "--debug",
                      cwd=folder)
    assert debug.returncode == 3
    assert "Traceback (most recent call last)" in debug.stderr and "return self.missing" in debug.stderr
    suite = run_bench("--debug", "suite", "--systems", "arm", "--controllers", "authored:Boom", "--scenarios",
                      "nominal", "--trajs", "1-4", "--duration", "1", "--out", "s", cwd=folder)
    assert suite.returncode == 0 and suite.stderr.count("return self.missing") == 4  # from the workers


def test_never_settled_is_not_not_given(folder):
    from flatloops.runner.case import run_case
    from flatloops.runner.results import load

    never = run_case("arm", 3, 0.1).metrics  # 0.1 s: far too short to settle
    assert never.settled is False and never.settling_time is None
    settled = run_case("arm", 3, 2.0).metrics
    assert settled.settled is True and settled.settling_time > 0
    proc = run_bench("arm", "--traj", "3", "--duration", "0.1", "--no-record", cwd=folder)
    assert "never settled" in proc.stdout
    suite = run_bench("suite", "--systems", "arm", "--controllers", "flatness", "--scenarios", "nominal",
                      "--trajs", "3", "--duration", "0.1", "--out", "s", cwd=folder)
    assert suite.returncode == 0, suite.stderr
    frame = load(folder / "s")
    assert not frame.settled.iloc[0] and frame.settling_time.isna().iloc[0]


def test_a_closed_pipe_ends_quietly_and_the_files_are_still_written(folder):
    for command in ([sys.executable, "-m", "bench"], [str(REPO / "missing")]):
        if command[0].endswith("missing"):
            import shutil

            script = shutil.which("flatloops-bench")
            if script is None:
                continue
            command = [script]
        proc = subprocess.run(f"{' '.join(command)} arm --traj 3 --duration 0.5 | head -1", shell=True,
                              cwd=folder, capture_output=True, text=True, executable="/bin/bash",
                              env={"PATH": "/usr/bin:/bin", "SHELLOPTS": "pipefail"})
        assert proc.returncode == 0, proc.stderr
        assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr
        assert len(proc.stdout.splitlines()) == 1
    assert (folder / "runs" / "arm-traj3-d0.5s.json").exists()


@pytest.mark.parametrize("suite", ["suite", *(pytest.param(s, marks=pytest.mark.ci)  # those in .ci/run
                                              for s in ("suite-robots", "suite-flex"))])
def test_plot_draws_every_committed_suite(folder, suite):
    pytest.importorskip("matplotlib")
    proc = run_bench("plot", "--results", str(REPO / "results" / suite), "--out", f"{suite}.png", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    assert (folder / f"{suite}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_draws_any_controller_and_a_suite_with_an_outside_one(folder):
    pytest.importorskip("matplotlib")
    proc = run_bench("plot", "--controllers", "flatness-i,smc,authored:Plain", "--duration", "0.5", "--out",
                     "c.png", cwd=folder)
    assert proc.returncode == 0, proc.stderr  # flatness-i raised KeyError before
    suite = run_bench("suite", "--systems", "arm", "--controllers", "flatness,authored:Plain", "--scenarios",
                      "nominal,noise", "--trajs", "3", "--seeds", "1", "--duration", "0.5", "--out", "s",
                      cwd=folder)
    assert suite.returncode == 0, suite.stderr
    drawn = run_bench("plot", "--results", "s", "--out", "s.png", cwd=folder)
    assert drawn.returncode == 0, drawn.stderr
    bad = run_bench("plot", "--results", "nowhere", "--out", "x.png", cwd=folder)
    assert bad.returncode == 2 and "no results.jsonl" in bad.stderr


def test_resume_with_a_matrix_that_leaves_out_rows_is_refused_and_a_larger_one_extends(folder):
    common = ["suite", "--systems", "arm", "--scenarios", "nominal", "--duration", "0.5", "--out", "s"]
    first = run_bench(*common, "--controllers", "flatness,pd", "--trajs", "1-2", cwd=folder)
    assert first.returncode == 0, first.stderr
    for extra in (["--controllers", "flatness", "--trajs", "1-2"],
                  ["--controllers", "flatness,pd", "--trajs", "1"]):
        again = run_bench(*common, *extra, "--resume", cwd=folder)
        assert again.returncode == 2, again.stderr
        assert "rows outside this suite's matrix (e.g. arm/" in again.stderr
    larger = run_bench(*common, "--controllers", "flatness,pd", "--trajs", "1-3", "--resume", cwd=folder)
    assert larger.returncode == 0 and "4 already in" in larger.stderr
    board = (folder / "s" / "leaderboard.md").read_text()
    assert board.count("(3 trajectories)") == 1  # the leaderboard of the whole, larger matrix


def test_every_result_file_says_what_made_it(folder):
    import importlib.metadata
    import platform

    import rerun as rr

    from bench.leaderboard import leaderboard

    truth = {"python": platform.python_version(),
             **{name: importlib.metadata.version(name) for name in ("mujoco", "pin", "numpy")},
             "flatloops": importlib.metadata.version("flatloops")}
    single = run_bench("arm", "--traj", "3", "--duration", "0.5", "--out", "one.rrd", cwd=folder)
    assert single.returncode == 0, single.stderr
    made = json.loads((folder / "one.json").read_text())["provenance"]
    assert {k: made[k] for k in truth} == truth and "commit" in made
    texts = [c for c in rr.chunk.RrdReader(str(folder / "one.rrd")).stream()
             if c.entity_path == "/arm/provenance"]
    assert texts  # the recording carries it (and its summary tab says it in words)
    suite = run_bench("suite", "--systems", "arm", "--controllers", "pd", "--scenarios", "nominal", "--trajs",
                      "3", "--duration", "0.5", "--out", "s", cwd=folder)
    assert suite.returncode == 0, suite.stderr
    (row,) = _rows(folder / "s" / "results.jsonl")
    assert row["provenance"] == made
    assert json.loads((folder / "s" / "suite.json").read_text())["provenance"] == made
    board = (folder / "s" / "leaderboard.md").read_text()
    assert f"Made with flatloops {truth['flatloops']}" in board and f"mujoco {truth['mujoco']}" in board
    assert board.count("Made with") == 1
    old = dict(row)
    old.pop("provenance")
    assert "Made with not recorded" in leaderboard([old]) and leaderboard([row, old]).count("Made with") == 1


def test_a_sweep_resumes_its_own_matrix_only(folder):
    common = ["sweep", "--grid", "k1=4,6", "--duration", "0.5", "--out", "w"]
    assert run_bench(*common, "--trajs", "3", cwd=folder).returncode == 0
    assert run_bench(*common, "--trajs", "2-3", "--resume", cwd=folder).returncode == 0  # extends it
    again = run_bench(*common, "--trajs", "2", "--resume", cwd=folder)
    assert again.returncode == 2 and "rows outside this sweep's matrix" in again.stderr, again.stderr


def test_the_commit_is_dirty_for_a_change_of_the_code_not_of_the_results(tmp_path):
    """Regenerating a committed suite in place rewrites results/: its rows still name a clean
    commit; a change of the code marks them -dirty."""
    tree = tmp_path / "tree"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), "HEAD"], check=True,
                   capture_output=True, timeout=120)
    try:
        def commit() -> str:
            code = "from flatloops.util.provenance import _commit; print(_commit())"
            return subprocess.run([sys.executable, "-c", code], cwd=tree, capture_output=True, text=True,
                                  env={**os.environ, "PYTHONPATH": str(tree)}, timeout=60).stdout.strip()

        head = subprocess.run(["git", "-C", str(tree), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
        assert commit() == head
        (tree / "README.md").write_text("changed\n")
        (tree / "results" / "suite" / "results.jsonl").unlink()
        assert commit() == head  # results and docs are not the code
        metrics = tree / "flatloops" / "runner" / "metrics.py"
        metrics.write_text(metrics.read_text() + "\n")
        assert commit() == head + "-dirty"
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)],
                       capture_output=True, timeout=120)
