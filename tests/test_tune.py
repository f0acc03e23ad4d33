"""python -m bench tune: CMA-ES improves a deliberately bad start on the cases it tunes on and on
cases it never saw; the tuned point given back on the command line runs the held-out row it
reports; an interrupted search resumes to the same result; bad input is one line, exit 2."""

from __future__ import annotations

import json

import pytest

from conftest import run_bench

SEARCH = [
    "tune",
    "--system",
    "arm",
    "--params",
    "k1,k2",
    "--start",
    "k1=0.6,k2=1.5",
    "--trajs",
    "2,3",
    "--holdout-trajs",
    "4,5",
    "--duration",
    "3.5",
    "--generations",
    "3",
    "--popsize",
    "6",
    "--jobs",
    "1",
    "--out",
    "t",
]


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tune")
    proc = run_bench(*SEARCH, cwd=folder, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return folder, proc, json.loads((folder / "t" / "tune.json").read_text())


def test_a_bad_start_improves_on_the_tuning_and_the_held_out_cases(tuned):
    folder, proc, summary = tuned
    start, best = summary["start"], summary["best"]
    assert best["tuning"] < start["tuning"] / 10  # 0.15 rad -> below 0.015
    assert best["holdout"] < start["holdout"] / 10  # on trajectories 4 and 5, never tuned on
    assert summary["holdout"]["trajs"] == [4, 5]
    assert len(summary["evaluations"]) == 1 + 3 * 6
    assert (folder / "t" / "tune.md").is_file() and (folder / "t" / "tune.png").is_file()
    assert "use it: python -m bench arm --traj N --controller flatness --k1" in proc.stdout


def test_the_tuned_point_given_back_runs_the_held_out_row(tuned, tmp_path):
    folder, _, summary = tuned
    (row,) = [
        json.loads(line)
        for line in (folder / "t" / "holdout" / "results.jsonl").read_text().splitlines()
        if json.loads(line)["trajectory"] == 4 and json.loads(line)["point"] == summary["best"]["point"]
    ]
    proc = run_bench(
        "arm",
        "--traj",
        "4",
        "--duration",
        "3.5",
        *summary["command"].split(),
        "--no-record",
        "--json",
        "m.json",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "m.json").read_text())["metrics"]["rms_e13"] == row["metrics"]["rms_e13"]


def test_an_interrupted_search_resumes_to_the_same_result(tuned, tmp_path):
    folder, _, summary = tuned
    (tmp_path / "t").mkdir()
    lines = (folder / "t" / "results.jsonl").read_text().splitlines()
    (tmp_path / "t" / "results.jsonl").write_text("\n".join(lines[:17]) + "\n")  # cut inside generation 2
    (tmp_path / "t" / "suite.json").write_text((folder / "t" / "suite.json").read_text())
    again = run_bench(*SEARCH, cwd=tmp_path, timeout=600)
    assert again.returncode == 2 and "--resume" in again.stderr  # an existing search is not overwritten
    proc = run_bench(*SEARCH, "--resume", cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "17 already in" in proc.stderr
    resumed = json.loads((tmp_path / "t" / "tune.json").read_text())
    assert resumed["evaluations"] == summary["evaluations"] and resumed["best"] == summary["best"]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--params", "k1,foo"], "has no parameter 'foo'"),
        (["--params", "k1", "--range", "k1=5:5"], "'k1=5:5' is not NAME=LOW:HIGH with LOW < HIGH"),
        (["--params", "k1", "--range", "k1=-1:5"], "k1=-1:5 is empty or not positive"),
    (["--params", "k3"], "k3 is not a gain of arm"),
        (["--params", "k1", "--start", "k1=100", "--range", "k1=1:20"], "outside its range"),
        (
            ["--controller", "flatness-dob", "--params", "bandwidth", "--range", "bandwidth=10:100000"],
            "bandwidth",
        ),
        (["--params", "k1", "--trajs", "1-8"], "no trajectory is left to hold out"),
        (["--params", "k1", "--duration", "2"], "no steady part"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, extra, message):
    from bench.cli import main

    monkeypatch.chdir(tmp_path)
    argv = [
        "tune",
        "--system",
        "arm",
        "--out",
        "t",
        *(extra if "--params" in extra else ["--params", "k1,k2", *extra]),
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "t" / "results.jsonl").exists()
