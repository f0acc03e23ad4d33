"""The declared lowest versions hold: the library refuses older ones in one line, and the smoke
tests (marked floors: this module, the controller interface's, the environments' checks) pass at
the floors themselves, in the environment .ci/run installs from ``.ci/floors.py``; in the quick
command they run at the locked versions."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from conftest import run_bench
from flatloops.requirements import FLOORS, check, too_old, version_tuple

pytestmark = pytest.mark.floors
REPO = Path(__file__).resolve().parent.parent
SYSTEMS = ["arm", "auv", "ur5", "panda", "flexarm", "flexarm-stiff", "rov"]


def test_the_checked_floors_are_those_pyproject_declares():
    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    lower = {r.split(">=")[0].strip(): r.split(">=")[1].split(",")[0].strip() for r in declared if ">=" in r}
    assert {name: lower[name] for name in FLOORS} == FLOORS


def test_versions_compare_by_their_release_numbers():
    assert version_tuple("3.17.0rc1") == (3, 17, 0) and version_tuple("4.1.0.post2") == (4, 1, 0)
    assert too_old("3.2.7", "3.17") and too_old("2.1.3", "2.2")
    assert not too_old("3.17.0", "3.17") and not too_old("3.10.0", "3.3.1")
    assert not too_old("4.1.0", "3.17")
    check()  # the environment running this test meets them


def test_a_mujoco_below_the_floor_is_one_line_and_exit_2(tmp_path):
    fake = ("import importlib.metadata as m, runpy, sys\nreal = m.version\n"
            "m.version = lambda name: '3.2.7' if name == 'mujoco' else real(name)\n"
            "sys.argv = ['bench', 'arm', '--traj', '3']\nrunpy.run_module('bench', run_name='__main__')\n")
    proc = subprocess.run([sys.executable, "-c", fake], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"bench: error: flatloops needs mujoco >= {FLOORS['mujoco']}, and mujoco "
                                   f"3.2.7 is installed: pip install --upgrade 'mujoco>={FLOORS['mujoco']}'")
    assert not list(tmp_path.iterdir())  # nothing ran


@pytest.mark.ci  # (the quick command checks these cases otherwise: tests/test_closed_loop.py and others)
@pytest.mark.parametrize("system", SYSTEMS)
def test_the_main_job_of_each_system_meets_its_thresholds(system, tmp_path):
    proc = run_bench(system, "--traj", "3", "--check", "--json", "run.json", "--no-record", cwd=tmp_path,
                     timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "ok"


def test_the_rov_allocates_its_thrust_with_the_qp(tmp_path):
    proc = run_bench("rov", "--traj", "2", "--duration", "2", "--param", "allocation=qp", "--no-record",
                     "--json", "run.json", cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "run.json").read_text())["status"] == "ok"


@pytest.mark.ci  # (the quick command runs suites in tests/test_suite.py)
def test_a_small_suite_writes_its_rows_and_leaderboard(tmp_path):
    out = tmp_path / "suite"
    proc = run_bench("suite", "--systems", "arm,auv", "--controllers", "flatness,pd", "--scenarios",
                     "nominal,noise", "--seeds", "1", "--trajs", "1-4", "--duration", "2", "--jobs", "2",
                     "--out", str(out), cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 2 * 2 * 2 * 4 and all(r["status"] == "ok" for r in rows)
    assert "| flatness |" in (out / "leaderboard.md").read_text()


@pytest.mark.parametrize("system", SYSTEMS)
def test_the_real_loop_runs_on_every_system(system):
    """The friction callback (compiled against the installed MuJoCo's headers), the actuator
    stages and the velocity limits, at the floors too: every system's real loop runs, and where
    it has friction the plant's friction is really there (the error differs from nominal's)."""
    from flatloops.runner.case import run_case

    real = run_case(system, 3, 1.0, scenarios=("real",))
    nominal = run_case(system, 3, 1.0)
    assert real.run.status == "ok" and len(real.run.t) == len(nominal.run.t)
    assert not np.array_equal(real.run.e13, nominal.run.e13)
