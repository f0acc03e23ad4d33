"""The suite on Ray: the same rows as the local process pool, a lost worker costs only its
retried batch, and a suite resumes across executors."""

from __future__ import annotations

import json
import os

import pytest

from conftest import run_bench
from flatloops.util.compute_time import without_timing

pytest.importorskip("ray")
pytestmark = pytest.mark.ci  # Ray starts a cluster per suite: .ci/run runs these, not the quick command

MATRIX = ["--systems", "arm", "--controllers", "flatness,pd", "--scenarios", "nominal,noise", "--seeds", "2",
          "--duration", "1", "--jobs", "2"]


def _rows(folder) -> dict:
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines()]
    keyed = {(r["controller"], r["scenario"], r["trajectory"], r["seed"]): without_timing(r) for r in rows}
    assert len(keyed) == len(rows)  # no case twice
    return keyed


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "suite"
    proc = run_bench("suite", *MATRIX, "--trajs", "1-4", "--out", str(out), cwd=out.parent, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return _rows(out)


def test_ray_gives_the_rows_of_the_local_pool(local, tmp_path):
    out = tmp_path / "ray"
    proc = run_bench("suite", *MATRIX, "--trajs", "1-4", "--out", str(out), "--executor", "ray", cwd=tmp_path,
                     timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert _rows(out) == local and len(local) == 24


def test_a_lost_worker_costs_only_its_batch_which_is_retried(local, tmp_path):
    marker = tmp_path / "killed-once"
    out = tmp_path / "ray"
    env = {**os.environ, "FLATLOOPS_FAULT_KILL_ONCE": str(marker)}
    proc = run_bench("suite", *MATRIX, "--trajs", "1-4", "--out", str(out), "--executor", "ray", cwd=tmp_path,
                     timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    assert marker.exists()  # a worker did die mid-suite
    assert _rows(out) == local


def test_a_suite_resumes_across_executors(local, tmp_path):
    out = tmp_path / "mixed"
    first = run_bench("suite", *MATRIX, "--trajs", "1-2", "--out", str(out), cwd=tmp_path, timeout=300)
    assert first.returncode == 0, first.stderr
    again = run_bench("suite", *MATRIX, "--trajs", "1-4", "--out", str(out), "--resume", "--executor", "ray",
                      cwd=tmp_path, timeout=300)
    assert again.returncode == 0, again.stderr
    assert "12 already in" in again.stderr
    assert _rows(out) == local
