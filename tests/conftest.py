"""Shared fixtures: heavy objects built once per session."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# Offscreen rendering (tests/test_render.py) without a display: MuJoCo picks its OpenGL backend
# when it is imported, so before flatloops imports it; EGL is Mesa's (what .ci/run installs).
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from flatloops.parameters.mjcf import asset_path  # noqa: E402
from flatloops.runner.case import run_case  # noqa: E402
from flatloops.systems import SYSTEMS  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def arm():
    return SYSTEMS.get("arm")


@pytest.fixture(scope="session")
def arm_xml() -> Path:
    return asset_path("planar_arm.xml")


def nominal_results(system: str) -> dict:
    """The eight trajectories of ``system`` at the defaults, as :func:`run_case` gives them:
    stepped together on the batched path, whose runs are bitwise the single runs (states
    included; test_batch.py holds it), about 3x quicker; one by one where the plants cannot batch
    (a Python hydrodynamics callback, when the C kernel is unavailable)."""
    from flatloops.runner.batch import batchable
    from flatloops.runner.batch_rows import simulate_started
    from flatloops.runner.case import start_case

    numbers = list(SYSTEMS.get(system).trajectories)
    started = [start_case(system, n) for n in numbers]
    if not batchable([s.case.plant for s in started]):
        for s in started:
            s.case.plant.close()
        return {n: run_case(system, n) for n in numbers}
    runs = simulate_started(started, keep_states=True)
    results = {}
    for n, s, run in zip(numbers, started, runs, strict=True):
        with s.case.plant:
            results[n] = s.finish(run)
    return results


@pytest.fixture(scope="session")
def nominal_arm_runs():
    """All eight arm trajectories at the defaults, run once for the session."""
    return nominal_results("arm")


@pytest.fixture(scope="session")
def nominal_auv_runs():
    """All eight AUV trajectories at the defaults, run once for the session."""
    return nominal_results("auv")


@pytest.fixture(scope="session")
def nominal_robot_runs():
    """All eight trajectories of UR5 and Panda at the defaults, run once for the session."""
    return {(name, n): result for name in ("ur5", "panda") for n, result in nominal_results(name).items()}


def run_bench(*args: str, cwd: Path, timeout: float = 120,
              env: dict | None = None) -> subprocess.CompletedProcess:
    """``python -m bench ARGS`` in a subprocess, from ``cwd`` (with ``env``, default this one)."""
    env = dict(os.environ if env is None else env, RERUN_STRICT="0")
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env)


def same_rows(a: dict, b: dict, rel: float = 1e-12) -> None:
    """Rows ``a`` and ``b`` agree in status (ok) and in every metric to ``rel``."""
    import math

    import numpy as np

    assert a["status"] == b["status"] == "ok"
    for key, value in a["metrics"].items():
        other = b["metrics"][key]
        if isinstance(value, float) and math.isfinite(value):
            assert other == pytest.approx(value, rel=rel, abs=1e-300), key
        elif isinstance(value, list):
            np.testing.assert_allclose(other, value, rtol=rel, err_msg=key)
        else:
            assert other == value, key


def python_pd():
    """The law of the example FMU and the example ZeroMQ clients in Python, their independent twin
    (bench.perf_ways.InProcessPD, which perf --ways times them against)."""
    from bench.perf_ways import InProcessPD

    return InProcessPD

