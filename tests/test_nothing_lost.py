"""Nothing lost, nothing silent: a suite interrupted by SIGINT or SIGKILL at random moments and
resumed ends with the rows of an uninterrupted one; no orphan worker, no stray temporary file;
a single run's recording and JSON always belong to the same run; stale temporaries are cleaned;
a run without a steady part says so."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rerun as rr

from bench.cli import main
from conftest import run_bench
from flatloops.runner.results import read_results
from flatloops.runner.rows import case_key
from flatloops.util.compute_time import without_timing
from flatloops.util.io import remove_stale_temporaries, temporary_path

MATRIX = ["--systems", "arm", "--controllers", "flatness,pd", "--scenarios", "nominal,noise", "--seeds", "2",
          "--trajs", "1-8", "--duration", "1", "--jobs", "2", "--batch-size", "4"]  # 48 runs, 12 batches


def _suite(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "bench", "suite", *MATRIX, "--out", str(out), *extra],
                            cwd=out.parent, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry.name))
    return out


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")


def _comparable(rows: list[dict]) -> dict[str, dict]:
    return {case_key(r): without_timing(r) for r in rows}


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, dict]:
    out = tmp_path_factory.mktemp("ref") / "suite"
    proc = _suite(out)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    return _comparable(read_results(out / "results.jsonl").rows)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_interrupted_suites_resume_to_the_uninterrupted_rows(reference, tmp_path, sig):
    rng = random.Random(int(os.environ.get("FLATLOOPS_FAULT_SEED", "1234")) + int(sig))  # vary to explore
    out = tmp_path / "suite"
    orphans, interrupted = [], 0
    for attempt in range(5):
        results = out / "results.jsonl"
        before = len(read_results(results).rows) if results.exists() else 0
        proc = _suite(out, *(["--resume"] if attempt else []))
        time.sleep(0.15)  # the interpreter's own start (its site module), before any code of bench runs
        target, deadline = before + rng.randint(0, 6), time.time() + 60
        while time.time() < deadline and proc.poll() is None and (
                not results.exists() or results.read_bytes().count(b"\n") < target):
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 0.08))  # anywhere: start-up, between rows, while writing one
        workers = _children(proc.pid)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
        if proc.returncode == 0:
            continue  # finished before the signal
        assert proc.returncode == (130 if sig == signal.SIGINT else -9), err
        assert "Traceback" not in err
        interrupted += 1
        orphans += workers
    assert interrupted >= 3 and orphans  # the signals did land mid-suite, with workers running
    deadline = time.time() + 10
    while time.time() < deadline and not all(_gone(pid) for pid in orphans):
        time.sleep(0.1)
    assert [pid for pid in orphans if not _gone(pid)] == []  # workers end with their parent
    final = _suite(out, "--resume")
    _, err = final.communicate(timeout=300)
    assert final.returncode == 0, err
    rows = read_results(out / "results.jsonl").rows
    assert len(rows) == len({case_key(r) for r in rows})  # no duplicate keys
    assert _comparable(rows) == reference  # key for key, metric for metric
    assert [p.name for p in out.rglob(".*")] == []  # no stray temporary file


def _recording_id(path: Path) -> str:
    return rr.chunk.RrdReader(str(path)).recordings()[0].recording_id


def _interrupt_self(*_args, **_kwargs) -> None:
    os.kill(os.getpid(), signal.SIGINT)


@pytest.mark.parametrize("moment", ["simulation", "recording", "json"])
def test_ctrl_c_at_any_moment_leaves_a_recording_and_json_of_the_same_run(tmp_path, monkeypatch, moment):
    import flatloops.runner.record
    import flatloops.runner.sim
    import flatloops.util.io

    monkeypatch.chdir(tmp_path)
    argv = ["arm", "--traj", "3", "--duration", "1", "--out", "pair.rrd"]
    assert main([*argv, "--k1", "3"]) == 0
    first = json.loads(Path("pair.json").read_text())
    assert first["run_id"] == _recording_id(Path("pair.rrd"))
    if moment == "simulation":
        original = flatloops.runner.sim.Episode.apply

        def apply(self, out):
            if self.k == 300:  # what SIGINT's default handler raises, raised where it lands:
                # a signal sent from here is handled at the interpreter's next check, which can
                # fall inside a finaliser the garbage collector runs, where Python ignores the
                # exception (seen once in a few full runs): then nothing was interrupted at all
                raise KeyboardInterrupt
            return original(self, out)

        monkeypatch.setattr(flatloops.runner.sim.Episode, "apply", apply)
    elif moment == "recording":
        original_log = flatloops.runner.record.log_run

        def log_run(*args, **kwargs):
            _interrupt_self()
            return original_log(*args, **kwargs)

        monkeypatch.setattr(flatloops.runner.record, "log_run", log_run)
    else:
        original_write = flatloops.util.io.write_text

        def write_text(*args, **kwargs):
            _interrupt_self()
            return original_write(*args, **kwargs)

        monkeypatch.setattr(flatloops.util.io, "write_text", write_text)
    assert main([*argv, "--k1", "4"]) == 130
    second = json.loads(Path("pair.json").read_text())
    assert second["run_id"] == _recording_id(Path("pair.rrd"))  # the same run, whichever it is
    assert second["run_id"] != first["run_id"] and second["settings"]["k1"] == [4.0, 4.0, 4.0]
    assert second["status"] == ("interrupted" if moment == "simulation" else "ok")
    assert [p.name for p in tmp_path.rglob(".*")] == []


def test_stale_temporaries_of_dead_runs_are_removed_and_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    dead_pid = int(dead.stdout)
    runs = tmp_path / "runs"
    runs.mkdir()
    stale = runs / f".arm-traj1.rrd.{dead_pid}-abc123.tmp"
    stale.write_text("half a recording")
    live = temporary_path(runs / "other.json")
    live.write_text("being written")
    other = runs / ".hidden-but-mine.tmp"
    other.write_text("not ours")
    proc = run_bench("arm", "--traj", "1", "--duration", "0.1", "--no-record", "--json",
                     str(runs / "x.json"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert not stale.exists() and live.exists() and other.exists()
    assert remove_stale_temporaries(runs) == []


def test_a_run_without_a_steady_part_says_so_and_check_fails(tmp_path):
    proc = run_bench("arm", "--traj", "3", "--duration", "1", "--no-record", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "rms_e13 (t >= 3 s) [rad]                   no steady part" in proc.stdout
    data = json.loads((tmp_path / "runs" / "arm-traj3-d1s.json").read_text())
    assert data["metrics"]["rms_e13"] is None and data["metrics"]["V_floor"] is None
    from dataclasses import replace

    from bench.thresholds import violations
    from flatloops.runner.case import run_case

    # a run of the thresholds' 10 s that ended (diverged) before its steady part: the check fails
    metrics = replace(run_case("arm", 3, duration=1.0).metrics, duration=10.0)
    failed = violations(metrics, "arm", 3)
    assert any("rms_e13 has no value (no steady part" in line for line in failed)


def test_a_diverged_run_reports_one_time_everywhere(tmp_path):
    proc = run_bench("arm", "--traj", "1", "--k2", "5000", "--rate", "100", "--no-record", cwd=tmp_path)
    assert proc.returncode == 3
    message = proc.stderr.strip().splitlines()[-1]
    data = json.loads((tmp_path / "runs" / "arm-traj1-100hz-k2_5000.json").read_text())
    t = float(message.split("at t = ")[1].split(" s")[0])
    assert data["metrics"]["duration"] == pytest.approx(t, abs=5e-5)
    assert data["metrics"]["rms_e13"] is None  # it ended long before the steady part
    assert "no steady part" in proc.stdout
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()  # MuJoCo's warning went to memory, not a file


def test_resume_cuts_off_a_torn_last_line_and_keeps_every_other_byte(tmp_path):
    args = ["suite", "--systems", "arm", "--controllers", "flatness", "--scenarios", "nominal", "--trajs",
            "1-3", "--duration", "1", "--jobs", "1", "--out", str(tmp_path / "s")]
    assert run_bench(*args, cwd=tmp_path).returncode == 0
    results = tmp_path / "s" / "results.jsonl"
    whole = results.read_bytes()
    lines = whole.splitlines(keepends=True)
    results.write_bytes(b"".join(lines[:2]) + lines[2][:25])  # as a kill during the write leaves it
    again = run_bench(*args, "--resume", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert f"suite: dropped the torn last line of {results} (an interrupted write); 2 whole rows kept" \
        in again.stderr
    after = results.read_bytes()
    assert after.startswith(b"".join(lines[:2])) and len(read_results(results).rows) == 3


@pytest.mark.ci  # two minutes of a loaded machine: .ci/run runs it, not the quick command
def test_ctrl_c_ends_a_suite_of_long_batches_at_once_under_load(tmp_path):
    """Ctrl-C while both workers are inside long batches, with the cores busy: the suite ends
    within seconds (it waited for the running batches before: about 80 s under load), keeps the
    rows of what finished, and leaves no worker behind."""
    burners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        out = tmp_path / "long"
        proc = subprocess.Popen([sys.executable, "-m", "bench", "suite", "--systems", "arm", "--controllers",
                                 "flatness,pd", "--scenarios", "nominal", "--trajs", "1-8", "--duration",
                                 "60", "--jobs", "2", "--batch-size", "8", "--out", str(out)],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 120
        while time.time() < deadline and len(_children(proc.pid)) < 2:
            time.sleep(0.05)
        workers = _children(proc.pid)
        time.sleep(3.0)  # well inside the first batches (each takes minutes here)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        took = time.monotonic() - sent
    finally:
        for burner in burners:
            burner.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    assert took < 5.0, f"Ctrl-C took {took:.1f} s to end the suite"
    assert len(workers) >= 2
    deadline = time.time() + 10
    while time.time() < deadline and not all(_gone(pid) for pid in workers):
        time.sleep(0.1)
    assert [pid for pid in workers if not _gone(pid)] == []
    assert read_results(out / "results.jsonl").rows == []  # no batch had finished: nothing half-kept
