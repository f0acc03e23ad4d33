"""What a benchmark owes the other laws when one misbehaves: a controller that hangs, kills its
process (``os._exit``, a segfault) or calls ``sys.exit`` costs only its own rows, each marked,
and a single run ends in time with its own exit code (the laws: tests/laws/misbehaving.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import run_bench
from flatloops.runner.rows import case_key
from flatloops.util.compute_time import without_timing

LAWS = Path(__file__).parent / "laws"
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(LAWS), os.environ.get("PYTHONPATH", "")])}
TIMEOUT = 3.0
MATRIX = ["--systems", "arm", "--scenarios", "nominal,noise", "--seeds", "1", "--trajs", "1-2",
          "--duration", "1", "--jobs", "2"]
BAD = {"misbehaving:Hangs": "timeout", "misbehaving:Exits": "crashed", "misbehaving:Segfaults": "crashed",
       "misbehaving:CallsSysExit": "failed"}


def _rows(folder: Path) -> dict[str, dict]:
    return {case_key(r): r for r in map(json.loads, (folder / "results.jsonl").read_text().splitlines())}


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("clean") / "suite"
    proc = run_bench("suite", *MATRIX, "--controllers", "flatness", "--out", str(out), cwd=out.parent,
                     env=ENV)
    assert proc.returncode == 0, proc.stderr
    return _rows(out)


def _suite_beside_flatness(tmp_path: Path, *extra: str):
    out = tmp_path / "suite"
    begun = time.perf_counter()
    proc = run_bench("suite", *MATRIX, "--controllers", ",".join(["flatness", *BAD]),
                     "--timeout", str(TIMEOUT), "--out", str(out), *extra, cwd=tmp_path, env=ENV, timeout=300)
    return out, proc, time.perf_counter() - begun


def _check(out: Path, proc, clean: dict) -> None:
    assert proc.returncode == 3, proc.stderr  # the exit code of failed runs
    assert "Traceback" not in proc.stderr
    rows = _rows(out)
    assert len(rows) == 4 * (1 + len(BAD))
    for key, row in clean.items():  # the flatness rows are those of a clean suite, bitwise
        assert without_timing(rows[key]) == without_timing(row)
    for law, status in BAD.items():
        mine = [r for r in rows.values() if r["controller"] == law]
        assert [r["status"] for r in mine] == [status] * 4, (law, [r["failure"] for r in mine])
        for r in mine:
            assert "t = 0.2000 s" in r["failure"]  # where it went wrong, in simulated time
    failures = {r["controller"]: r["failure"] for r in rows.values()}
    assert "exit code 7" in failures["misbehaving:Exits"]
    assert "signal 11 (SIGSEGV)" in failures["misbehaving:Segfaults"]
    assert "SystemExit" in failures["misbehaving:CallsSysExit"]
    lost = [line for line in proc.stderr.splitlines() if line.startswith("suite: arm/misbehaving:")]
    assert len(lost) == 12 and all(" timeout: " in line or " crashed: " in line for line in lost)


def test_a_suite_with_laws_that_hang_exit_and_segfault_keeps_every_other_row(clean, tmp_path):
    out, proc, took = _suite_beside_flatness(tmp_path)
    _check(out, proc, clean)
    # the hanging batch is stopped after its limit, then its 4 runs alone, 2 at a time: 3 limits
    assert took < 3 * (TIMEOUT + 2.0) + 30.0
    before = (out / "results.jsonl").read_bytes()
    again = run_bench("suite", *MATRIX, "--controllers", ",".join(["flatness", *BAD]), "--out", str(out),
                      "--resume", cwd=tmp_path, env=ENV)
    assert "20 already in" in again.stderr and "0 to go" in again.stderr, again.stderr
    assert (out / "results.jsonl").read_bytes() == before  # resume runs nothing that has a row


@pytest.mark.ci  # the same suite once more, run by run: .ci/run runs it
def test_without_batches_the_culprit_is_found_run_by_run(clean, tmp_path):
    out, proc, _ = _suite_beside_flatness(tmp_path, "--no-batch")
    _check(out, proc, clean)


@pytest.mark.ci
def test_on_ray_a_law_that_crashes_its_worker_is_neither_retried_for_ever_nor_a_success(clean, tmp_path):
    pytest.importorskip("ray")
    out, proc, _ = _suite_beside_flatness(tmp_path, "--executor", "ray")
    _check(out, proc, clean)


def test_sys_exit_in_step_is_the_controller_s_failure_exit_3_in_one_line(tmp_path):
    proc = run_bench("arm", "--traj", "1", "--duration", "1", "--controller", "misbehaving:CallsSysExit",
                     "--no-record", cwd=tmp_path, env=ENV)
    assert proc.returncode == 3
    errors = [line for line in proc.stderr.splitlines() if line.startswith("bench:")]
    assert errors == ["bench: run failed: controller failed at t = 0.2000 s: 'misbehaving:CallsSysExit' "
                      "raised SystemExit: 0"]
    data = json.loads(next(tmp_path.glob("runs/*.json")).read_text())
    assert data["status"] == "failed"


@pytest.mark.parametrize("law", ["CallsSysExit", "RaisesKeyboardInterrupt"])
def test_an_exit_in_build_or_its_own_interrupt_in_step_is_the_controller_s(tmp_path, law):
    from flatloops.runner.evaluation import evaluate

    sys.path.insert(0, str(LAWS))
    try:
        (row,) = evaluate(f"misbehaving:{law}", "arm", trajectories=[1], duration=1)
        (built,) = evaluate("misbehaving:ExitsInBuild", "arm", trajectories=[1], duration=1)
    finally:
        sys.path.remove(str(LAWS))
    assert row["status"] == "failed" and law.replace("Calls", "").replace("Raises", "") in row["failure"]
    assert built["status"] == "error" and "SystemExit" in built["failure"]


def test_a_single_run_past_its_timeout_ends_in_time_with_status_timeout(tmp_path):
    begun = time.perf_counter()
    proc = run_bench("arm", "--traj", "1", "--duration", "2", "--controller", "misbehaving:Hangs",
                     "--timeout", "5", "--json", "run.json", "--out", "run.rrd", cwd=tmp_path, env=ENV)
    took = time.perf_counter() - begun
    assert proc.returncode == 3, proc.stderr
    assert 5.0 < took < 5.0 + 6.0  # the limit, half a second's grace, the recording, starting Python
    assert "run timed out at t = 0.2000 s" in proc.stderr
    data = json.loads((tmp_path / "run.json").read_text())
    assert data["status"] == "timeout" and data["metrics"]["duration"] == pytest.approx(0.2, abs=2e-3)
    assert (tmp_path / "run.rrd").stat().st_size > 0  # what ran until then, recorded


@pytest.mark.parametrize("law", ["Hangs", "BlocksInC"])
def test_ctrl_c_ends_a_single_run_blocked_in_step_within_2_s(tmp_path, law):
    proc = subprocess.Popen([sys.executable, "-m", "bench", "arm", "--traj", "1", "--duration", "2",
                             "--controller", f"misbehaving:{law}", "--no-record"], cwd=tmp_path, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "simulating" in proc.stderr.readline()  # printed as the run starts
    time.sleep(3.0)  # well into the blocked step
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    took = time.perf_counter() - sent
    assert proc.returncode == 130, err
    assert took < 2.0, took
    assert "interrupted at t = 0.199 s" in err
    assert json.loads(next(tmp_path.glob("runs/*.json")).read_text())["status"] == "interrupted"


def test_evaluate_with_jobs_gives_crashed_rows_and_the_others(tmp_path):
    from flatloops.runner.evaluation import evaluate

    sys.path.insert(0, str(LAWS))
    try:
        rows = evaluate("misbehaving:Exits", "arm", trajectories=[1, 2], scenarios="nominal,noise",
                        duration=1, jobs=2)
        hung = evaluate("misbehaving:Hangs", "arm", trajectories=[1], duration=1, timeout=2)
    finally:
        sys.path.remove(str(LAWS))
    assert [r["status"] for r in rows] == ["crashed"] * 4
    assert all("exit code 7" in r["failure"] for r in rows)
    assert [r["status"] for r in hung] == ["timeout"]


def test_a_run_left_behind_in_this_process_does_not_stop_the_next(tmp_path):
    """``run_case(watched=True)`` leaves a blocked run behind at its limit; the stop it was given is
    its own, so the next run in the same process runs whole."""
    from flatloops.runner.case import run_case

    sys.path.insert(0, str(LAWS))
    try:
        begun = time.perf_counter()
        left = run_case("arm", 1, duration=1.0, controller="misbehaving:Hangs", timeout=1.0, watched=True)
        took = time.perf_counter() - begun
        after = run_case("arm", 1, duration=1.0, watched=True)
        plain = run_case("arm", 1, duration=1.0)
    finally:
        sys.path.remove(str(LAWS))
    assert left.run.status == "timeout" and left.metrics.duration == pytest.approx(0.2, abs=2e-3)
    assert took < 1.0 + 3.0
    assert after.run.status == "ok" and plain.run.status == "ok" and len(plain.run.t) == 1001


def test_a_sweep_beside_a_law_that_exits_keeps_the_other_rows(tmp_path):
    grid = ["--systems", "arm", "--controllers", "flatness,misbehaving:Exits", "--grid", "k1=3,5",
            "--duration",
            "1", "--jobs", "2", "--timeout", str(TIMEOUT)]
    proc = run_bench("sweep", *grid, "--out", str(tmp_path / "s"), cwd=tmp_path, env=ENV, timeout=300)
    assert proc.returncode == 3, proc.stderr
    rows = _rows(tmp_path / "s")
    status = {(r["controller"], r["point"]["k1"], r["trajectory"]): r["status"] for r in rows.values()}
    assert len(status) == 2 * 2  # (a sweep runs trajectory 3 unless told otherwise)
    assert {s for (c, _, _), s in status.items() if c == "flatness"} == {"ok"}
    assert {s for (c, _, _), s in status.items() if c != "flatness"} == {"crashed"}


def test_ctrl_c_while_a_slow_step_runs_ends_the_run_as_interrupted(tmp_path):
    """A law that returns from each step but spends its time there (20 ms a step): Ctrl-C lands
    while it is in ``step``, the step returns within the grace, and the run must say it was
    interrupted (not end "ok" halfway, exit 0: what the first form of the loop did)."""
    proc = subprocess.Popen([sys.executable, "-m", "bench", "arm", "--traj", "1", "--duration", "60",
                             "--controller", "misbehaving:Slow", "--no-record"], cwd=tmp_path, env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "simulating" in proc.stderr.readline()
    time.sleep(3.0)  # well past t = 0.2 s, where each step takes 20 ms
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted at t = " in err and "Traceback" not in err
    data = json.loads(next(tmp_path.glob("runs/*.json")).read_text())
    assert data["status"] == "interrupted" and 0.2 < data["metrics"]["duration"] < 60.0
