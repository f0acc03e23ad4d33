"""Controllers in other processes (``process:CMD``, ``zmq:ENDPOINT``): the reference clients of
examples/zmq-controller, in Python and in C (built here), give the rows of the same law run in
process to 1e-12; a client that exits mid-run costs its runs as ``crashed`` rows and the suite goes
on; a hung one times out; bad specs and parameters are one line."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import python_pd, run_bench, same_rows
from flatloops.runner.evaluation import evaluate

pytest.importorskip("zmq")
REPO = Path(__file__).parent.parent
CLIENT = REPO / "examples" / "zmq-controller" / "client.py"
PY_CLIENT = f"process:{sys.executable} {CLIENT}"
PythonPD = python_pd()


@pytest.fixture(scope="module")
def c_client(tmp_path_factory):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc)")
    where = REPO / "examples" / "zmq-controller" / "build.py"
    spec = importlib.util.spec_from_file_location("zmq_build", where)
    build = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build)
    return str(build.build(tmp_path_factory.mktemp("client") / "client"))


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_the_python_and_c_clients_give_the_in_process_rows(system, c_client):
    params = {"kp": 20.0, "kd": 3.0} if system == "arm" else {"kp": 100.0, "kd": 40.0}
    theirs = evaluate(PythonPD, system, trajectories=[1, 3], scenarios="nominal,noise", duration=3.0,
                      params=params)
    for spec in (PY_CLIENT, f"process:{c_client}"):
        mine = evaluate(spec, system, trajectories=[1, 3], scenarios="nominal,noise", duration=3.0,
                        params=params)
        assert [r["controller"] for r in mine] == [spec] * 4
        for a, b in zip(mine, theirs, strict=True):
            same_rows(a, b)
        assert all(r["compute"]["steps"] == 3001 for r in mine)  # the round trip is its compute time


@pytest.mark.parametrize("transport", ["tcp", "ipc"])
def test_a_client_already_running_is_connected_to(transport, tmp_path):
    from bench.perf_ways import free_port

    endpoint = (f"tcp://127.0.0.1:{free_port()}" if transport == "tcp" else f"ipc://{tmp_path}/c")
    server = subprocess.Popen([sys.executable, str(CLIENT), endpoint])
    try:
        mine = evaluate(f"zmq:{endpoint}", "arm", trajectories=[2], duration=2.0)
        theirs = evaluate(PythonPD, "arm", trajectories=[2], duration=2.0)
        same_rows(mine[0], theirs[0])
    finally:
        server.kill()
        server.wait()


def test_a_suite_of_a_process_controller_on_two_workers(tmp_path):
    proc = run_bench("suite", "--systems", "arm", "--controllers", f"{PY_CLIENT},flatness", "--trajs", "1-3",
                     "--scenarios", "nominal", "--duration", "2", "--jobs", "2", "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    mine = sorted((r for r in rows if r["controller"] == PY_CLIENT), key=lambda r: r["trajectory"])
    for a, b in zip(mine, evaluate(PythonPD, "arm", trajectories=[1, 2, 3], duration=2.0), strict=True):
        same_rows(a, b)


def test_a_client_that_exits_mid_run_costs_its_runs_as_crashed_rows(tmp_path, c_client):
    for spec in (f"{PY_CLIENT} --exit-at 0.05", f"process:{c_client} --exit-at 0.05"):
        proc = run_bench("suite", "--systems", "arm", "--controllers", f"{spec},flatness", "--trajs", "1-2",
                         "--scenarios", "nominal", "--duration", "0.5", "--jobs", "1", "--out", "out",
                         cwd=tmp_path)
        assert proc.returncode == 3, proc.stderr  # runs were lost; the rest ran
        rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
        got = sorted((r["controller"] == "flatness", r["trajectory"], r["status"]) for r in rows)
        # both runs crash at 0.05 s: the second got a new process after the first one's died
        assert got == [(False, 1, "crashed"), (False, 2, "crashed"), (True, 1, "ok"), (True, 2, "ok")], got
        for row in rows:
            if row["status"] == "crashed":
                assert "at t = 0.0500 s" in row["failure"] and "exited with code 7" in row["failure"]
        shutil.rmtree(tmp_path / "out")


def test_a_hung_client_times_out(tmp_path):
    started = time.monotonic()
    proc = run_bench("arm", "--traj", "1", "--duration", "0.5", "--controller", f"{PY_CLIENT} --hang-at 0.05",
                     "--param", "reply_timeout=0.5", "--no-record", cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert "run timed out at t = 0.0500 s" in proc.stderr and "no reply within 0.5 s" in proc.stderr
    assert time.monotonic() - started < 30


@pytest.mark.parametrize("argv, message", [
    (["--controller", f"{PY_CLIENT}", "--param", "gain=2"], "has no parameter 'gain'; it takes: kp, kd, ff, "
                                                          "reply_timeout"),
    (["--controller", "process:no-such-command-here"], "cannot start 'no-such-command-here'"),
    (["--controller", "process:true"], "did not describe itself: its process exited with code 0"),
    (["--controller", "zmq:tcp://10.1.2.3:5555"], "only local endpoints are connected to"),
])
def test_bad_remote_specs_are_one_line(tmp_path, argv, message):
    proc = run_bench("arm", "--traj", "1", "--duration", "0.1", *argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_without_pyzmq_it_is_one_line_naming_the_extra(tmp_path):
    blocker = tmp_path / "block"
    (blocker / "zmq").mkdir(parents=True)
    (blocker / "zmq" / "__init__.py").write_text("raise ImportError('no zmq here')\n")
    env = dict(os.environ, PYTHONPATH=f"{blocker}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = run_bench("arm", "--traj", "1", "--controller", PY_CLIENT, cwd=tmp_path, env=env)
    assert proc.returncode == 2
    assert proc.stderr.strip().endswith('needs pyzmq: pip install "flatloops[remote]"'), proc.stderr


def test_perf_ways_prints_each_way_with_its_ratio(capsys):
    """python -m bench perf --ways: every way in, for the same law, each a step time and a ratio
    to the in-process class (the figures themselves are the benchmark's, not asserted)."""
    pytest.importorskip("fmpy")
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc)")
    from bench.perf_ways import print_ways

    print_ways(0.2, 1)
    out = capsys.readouterr().out
    for label in ("in-process Python class (the reference)", "FMU, FMI 2.0, C", "FMU, FMI 3.0, C",
                  "ZeroMQ ipc, C client", "ZeroMQ tcp loopback, C client", "ZeroMQ ipc, Python client",
                  "flatness in process"):
        assert label in out, out
    assert "left out" not in out or "exported flatness" in out, out


def test_the_protocols_messages_read_back_what_was_written():
    """protocol.start and step against their readers (which the FMU server uses), including the
    elastic arms' four derivatives: every field back, bitwise."""
    import numpy as np

    from flatloops.controllers import protocol

    tag, session, body = protocol.split(protocol.start(7, 3, 6, 3, 4, 0.001, "flexarm", {"kp": 2.5}))
    assert (tag, session) == (protocol.START, 7)
    assert protocol.read_start(body) == {"version": protocol.VERSION, "n": 3, "entries": 6, "inputs": 3,
                                         "derivatives": 4, "period": 0.001, "system": "flexarm",
                                         "params": {"kp": 2.5}}
    rng = np.random.default_rng(1)
    x13, x46, ref = rng.normal(size=6), rng.normal(size=6), [rng.normal(size=3) for _ in range(5)]
    tag, session, body = protocol.split(protocol.step(7, 0.25, x13, x46, ref))
    t, a, b, back = protocol.read_step(body, 3, 6, 4)
    assert (tag, t) == (protocol.STEP, 0.25)
    np.testing.assert_array_equal(np.concatenate([a, b, *back]), np.concatenate([x13, x46, *ref]))
