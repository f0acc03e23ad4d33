"""Shared fixtures: heavy objects built once per session."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from flatloops.case import run_case
from flatloops.paths import asset_path
from flatloops.systems import SYSTEMS

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def arm():
    return SYSTEMS.get("arm")


@pytest.fixture(scope="session")
def arm_xml() -> Path:
    return asset_path("planar_arm.xml")


@pytest.fixture(scope="session")
def nominal_arm_runs():
    """All eight arm trajectories at the defaults, run once for the session."""
    return {n: run_case("arm", n) for n in SYSTEMS.get("arm").trajectories}


@pytest.fixture(scope="session")
def nominal_auv_runs():
    """All eight AUV trajectories at the defaults, run once for the session."""
    return {n: run_case("auv", n) for n in SYSTEMS.get("auv").trajectories}


@pytest.fixture(scope="session")
def nominal_robot_runs():
    """All eight trajectories of UR5 and Panda at the defaults, run once for the session."""
    return {(name, n): run_case(name, n) for name in ("ur5", "panda") for n in range(1, 9)}


def run_bench(*args: str, cwd: Path, timeout: float = 120,
              env: dict | None = None) -> subprocess.CompletedProcess:
    """``python -m bench ARGS`` in a subprocess, from ``cwd`` (with ``env``, default this one)."""
    env = dict(os.environ if env is None else env, RERUN_STRICT="0")
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env)
