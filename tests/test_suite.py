"""The suite: parallel runs, rows that survive an interruption, --resume, the leaderboard, and
the reduced CI matrix held to its thresholds."""

from __future__ import annotations

import importlib.util
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bench.leaderboard import cvar, leaderboard
from bench.suite import parse_trajectories
from bench.thresholds import ci_cases, expected_status, thresholds_for
from conftest import run_bench
from flatloops.errors import InvalidParameter
from flatloops.runner.evaluation import matrix
from flatloops.runner.rows import case_key

SMALL = ["--systems", "arm", "--controllers", "flatness,backstepping,ctc,pd", "--scenarios", "nominal",
         "--trajs", "1-8", "--duration", "2", "--jobs", "2"]


def rows_of(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_sigint_leaves_whole_rows_and_resume_finishes_without_redoing(tmp_path):
    out = tmp_path / "suite"
    proc = subprocess.Popen([sys.executable, "-m", "bench", "suite", *SMALL, "--out", str(out)],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = out / "results.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and (not results.exists() or len(results.read_text().splitlines()) < 4):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    first = rows_of(results)  # every line parses: rows are whole
    assert 4 <= len(first) < 32
    again = run_bench("suite", *SMALL, "--out", str(out), "--resume", cwd=tmp_path, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{len(first)} already in" in again.stderr
    rows = rows_of(results)
    assert len(rows) == 32 and len({case_key(r) for r in rows}) == 32
    assert rows[: len(first)] == first  # finished rows were not redone
    assert (out / "leaderboard.md").read_text().startswith("# flatloops leaderboard")


def test_record_writes_one_verified_recording_per_run(tmp_path):
    import rerun as rr

    out = tmp_path / "rec"
    proc = run_bench("suite", "--systems", "arm", "--controllers", "flatness,pd", "--scenarios", "slow",
                     "--trajs", "2", "--duration", "1", "--record", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    files = sorted(p.name for p in (out / "recordings").glob("*.rrd"))
    assert files == ["arm-flatness-slow-2-0.rrd", "arm-pd-slow-2-0.rrd"]
    for name in files:
        reader = rr.chunk.RrdReader(str(out / "recordings" / name))
        assert "/arm/lyapunov/V" in {c.entity_path for c in reader.stream()}


def test_an_existing_results_file_needs_resume(tmp_path):
    out = tmp_path / "s"
    out.mkdir()
    (out / "results.jsonl").write_text('{"a": 1}\n')
    proc = run_bench("suite", *SMALL, "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"bench: error: {out / 'results.jsonl'} exists; pass --resume to finish "
                                   "it or choose another --out")


BAD = [
    (["--controllers", "lqr"],
     "argument --controllers: unknown controller 'lqr'; known: flatness, backstepping, ctc, pd, "
     "flatness-i, flatness-dob, smc, adaptive, rigid-ctc, composite, flat-ff-pd, mpc, learned, "
     "or module:attribute of your own"),
    (["--scenarios", "nominal,wind"],
     "argument --scenarios: unknown scenario 'wind'; known: nominal, mismatch, noise, disturbance, "
     "saturation, bias, slow, failure, friction, actuators, real, sensing"),
    (["--controllers", ","],
     "argument --controllers: no controller given; known: flatness, backstepping, ctc, pd, "
     "flatness-i, flatness-dob, smc, adaptive, rigid-ctc, composite, flat-ff-pd, mpc, learned, "
     "or module:attribute of your own"),
    (["--jobs", "0"], "argument --jobs: 0 is not allowed; --jobs takes 1 or more"),
    (["--trajs", "1-x"], "argument --trajs: '1-x' is not a range like 1-8, 3 or 1,3,5-6"),
    (["--trajs", "0-3"], "argument --trajs: '0-3': trajectories are numbered 1-8, low to high"),
    (["--systems", "boat"], "argument --systems: unknown system 'boat'; known: arm, auv, ur5, panda, "
     "flexarm, flexarm-stiff, rov"),
    (["--controllers", "flatness,smc", "--param", "bandwidth=3"],
     "no controller given has parameter 'bandwidth' (flatness: allocation; smc: boundary_layer, "
     "switching_gain, allocation)"),
    (["--controllers", "smc", "--param", "boundary_layer=-1"],
     "controller 'smc': parameter boundary_layer = -1 rad/s or m/s is not allowed: it must be > 0 "
     "and finite"),
    (["--controllers", "smc", "--param", "boundary_layer=x"],
     "controller 'smc': parameter boundary_layer = 'x' is not allowed: it must be a number [rad/s or m/s]"),
]


@pytest.mark.parametrize("argv, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_suite_input_is_one_line_and_exit_2(tmp_path, argv, message):
    proc = run_bench("suite", *argv, "--out", str(tmp_path / "s"), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"bench: error: {message}"


def test_trajectory_ranges():
    assert parse_trajectories("1-8") == list(range(1, 9))
    assert parse_trajectories("3") == [3]
    assert parse_trajectories("1,3,5-6") == [1, 3, 5, 6]
    with pytest.raises(InvalidParameter):
        parse_trajectories("5-2")


def test_matrix_seeds_only_the_random_scenarios():
    cases = matrix(["arm"], ["flatness", "pd"], ["nominal", "noise", "mismatch+noise"], [1, 2], 3)
    count = {s: sum(c["scenario"] == s for c in cases) for s in ("nominal", "noise", "mismatch+noise")}
    assert count == {"nominal": 4, "noise": 12, "mismatch+noise": 12}


def test_cvar_and_leaderboard_on_known_rows():
    np.testing.assert_allclose(cvar(np.array([1.0, 2.0, 3.0, 4.0])), 3.5)
    np.testing.assert_allclose(cvar(np.array([1.0, 2.0, 3.0])), 2.5)  # worst ceil(1.5) = 2 values

    def row(controller, rms, status="ok", seed=0, traj=1):
        return {"system": "arm", "controller": controller, "scenario": "noise", "trajectory": traj,
                "seed": seed, "status": status,
                "metrics": {"rms_e13": rms, "max_e13": 2 * rms, "effort": 10.0}}

    rows = [row("a", 1.0), row("a", 3.0, seed=1), row("b", 0.5), row("b", 9.0, "diverged", seed=1)]
    text = leaderboard(rows)
    lines = [line for line in text.splitlines() if line.startswith("| a ") or line.startswith("| b ")]
    assert lines[0].startswith("| b | 0.5 |") and "| 1/2 |" in lines[0]  # b first: lower median
    assert lines[1] == "| a | 2 | 1 | 6 | 10 | 0/2 | 2 | 1 | 3 |"  # mean 2, std 1, CVaR 3


def test_ci_matrix_covers_every_controller_and_scenario():
    seen = {(c["system"], c["controller"], c["scenario"], c.get("estimator")) for c in ci_cases()}
    # rigid systems x their controllers (ur5, panda 9; the arm 10: learned; the AUV 9: learned, no
    # adaptive) x 7 scenarios, then the elastic ones (5 of their own and 2 robust ones; no mpc), then
    # the ROV (7 laws, no mpc, adaptive or learned, x 8 scenarios: its thruster failure too); then
    # the real loop: friction, actuators, real on the arms (the rigid three, the elastic two), and
    # actuators, real on the vehicles (no joints: no friction); then sensing with each built-in
    # estimator but truth: three on the rigid arms, two on the elastic ones and the AUV, one on the ROV
    assert len(seen) == ((10 + 9 + 9 + 9) * 7 + 2 * 7 * 7 + 7 * 8
                         + (10 + 9 + 9) * 3 + 2 * 7 * 3 + (9 + 7) * 2
                         + (10 + 9 + 9) * 3 + 2 * 7 * 2 + 9 * 2 + 7 * 1)


def test_every_ci_case_has_thresholds():
    for case in ci_cases():
        key = (case["system"], case["trajectory"], case["controller"], (case["scenario"],), case["duration"],
               case.get("estimator"))
        if expected_status(*key) == "diverged":  # measured so: it must go on diverging
            assert thresholds_for(*key) == {}
        else:
            assert {"rms_e13", "max_e13"} <= set(thresholds_for(*key))


def test_results_load_as_a_dataframe_gives_the_leaderboard_medians():
    """One call: the committed default suite as a DataFrame; its median rms e13 per group is the
    one the leaderboard prints (computed here by pandas, there by NumPy from the JSON rows)."""
    from flatloops.runner.results import load

    suite = Path(__file__).parent.parent / "results" / "suite"
    frame = load(suite)
    rows = [json.loads(line) for line in (suite / "results.jsonl").read_text().splitlines()]
    assert len(frame) == len(rows) and {"rms_e13", "peak_u_1", "peak_u_3", "tv_u", "bias_e13"} <= set(frame)
    ok = frame[(frame.status == "ok") & frame.rms_e13.notna()]
    medians = ok.groupby(["system", "scenario", "controller"]).rms_e13.median()
    for (system, scenario, controller), value in medians.items():
        mine = [r["metrics"]["rms_e13"] for r in rows
                if (r["system"], r["scenario"], r["controller"]) == (system, scenario, controller)
                and r["status"] == "ok" and r["metrics"]["rms_e13"] is not None]
        assert value == pytest.approx(float(np.median(mine)), rel=1e-15)


def test_results_load_refuses_what_is_not_there(tmp_path):
    from flatloops.runner.results import load

    with pytest.raises(InvalidParameter, match="no results at"):
        load(tmp_path)


def test_on_a_terminal_the_suite_shows_a_bar_with_rate_and_time_left(tmp_path):
    """stderr on a pseudo-terminal: tqdm's bar (runs done of total, runs per second, elapsed <
    left); the plain one-line-per-run log is for files and pipes."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a 100 x 24 terminal
    proc = subprocess.Popen([sys.executable, "-m", "bench", "suite", "--systems", "arm", "--controllers",
                             "flatness", "--scenarios", "nominal", "--trajs", "1-4", "--duration", "0.5",
                             "--jobs", "2", "--out", str(tmp_path / "s")], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=slave, text=True)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(master)
    text = b"".join(chunks).decode(errors="replace")
    assert proc.returncode == 0, text
    assert "4/4" in text and "run/s" in text and "<" in text  # count, rate, elapsed<left
    assert "[   1/4" not in text  # not the log lines


def test_param_reaches_the_controllers_that_declare_it_and_only_them(tmp_path):
    """``suite --param``: smc's rows are the single runs with that parameter, flatness's the
    runs without it (it declares none); the manifest keeps it, so resuming with another value
    is refused; the leaderboard says what ran."""
    from flatloops.runner.case import run_case
    from flatloops.util.io import finite_or_none

    out = tmp_path / "s"
    argv = ["--systems", "arm", "--controllers", "flatness,smc", "--scenarios", "nominal", "--trajs", "1-4",
            "--duration", "2", "--jobs", "2"]
    proc = run_bench("suite", *argv, "--param", "boundary_layer=0.004", "--out", str(out), cwd=tmp_path,
                     timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = rows_of(out / "results.jsonl")
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows)
    for row in rows:
        params = {"boundary_layer": 0.004} if row["controller"] == "smc" else None
        assert row.get("params") == params
        single = run_case("arm", row["trajectory"], 2.0, controller=row["controller"], params=params)
        assert row["metrics"] == finite_or_none(single.metrics.as_dict())
    default = run_case("arm", 3, 2.0, controller="smc")
    smc3 = next(r for r in rows if r["controller"] == "smc" and r["trajectory"] == 3)
    assert smc3["metrics"]["effort"] != finite_or_none(default.metrics.as_dict())["effort"]  # it acted
    assert json.loads((out / "suite.json").read_text())["settings"]["params"] == {"boundary_layer": 0.004}
    assert "Controller parameters: boundary_layer = 0.004 (smc)." in (out / "leaderboard.md").read_text()
    if importlib.util.find_spec("pandas"):
        from flatloops.runner.results import load

        frame = load(out)
        assert (frame[frame.controller == "smc"].param_boundary_layer == 0.004).all()
        assert frame[frame.controller == "flatness"].param_boundary_layer.isna().all()
    again = run_bench("suite", *argv, "--param", "boundary_layer=0.01", "--out", str(out), "--resume",
                      cwd=tmp_path)
    assert again.returncode == 2 and "was run with params = " in again.stderr, again.stderr
