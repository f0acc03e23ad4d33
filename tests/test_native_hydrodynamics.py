"""The AUV's C hydrodynamics callback against the Python one (the reference): bitwise."""

from __future__ import annotations

import numpy as np
import pytest

from flatloops.plants import callbacks, native_hydrodynamics
from flatloops.plants.auv import AUVPlant
from flatloops.plants.hydrodynamics import Sinusoids
from flatloops.runner.case import run_case
from flatloops.systems import SYSTEMS


@pytest.fixture(scope="module")
def c_available():
    if native_hydrodynamics.library() is None:
        pytest.skip("the C callback cannot be built here (announced on stderr)")


def _runs(scenario, controller="flatness"):
    c = run_case("auv", 3, duration=40.0, controller=controller, scenarios=(scenario,))
    with native_hydrodynamics.python_reference():
        python = run_case("auv", 3, duration=40.0, controller=controller, scenarios=(scenario,))
    return c, python


@pytest.mark.parametrize("scenario", ["nominal", *(pytest.param(s, marks=pytest.mark.ci) for s in  # the rest:
                                      ("mismatch", "noise", "disturbance", "saturation", "bias", "slow"))])
def test_c_and_python_hydrodynamics_are_bitwise_equal_over_40_s(c_available, scenario):
    c, python = _runs(scenario)
    assert c.plant.native and not python.plant.native
    for field in ("x13", "x46", "u", "e13"):
        np.testing.assert_array_equal(getattr(c.run, field), getattr(python.run, field), err_msg=field)
    assert c.metrics == python.metrics


def test_two_auvs_with_different_parameters_step_side_by_side(c_available):
    """Each model carries its own constants: a mismatched plant beside a nominal one, stepped in
    turn in one process, moves as each does alone."""
    from flatloops.scenarios import _auv_mismatch

    def alone(params):
        with AUVPlant(params=params) as plant:
            plant.reset(np.zeros(3), np.array([0.3, 0.1, 0.05]))
            for _ in range(500):
                plant.actuate(np.array([5.0, -3.0, 0.2]))
                plant.step()
            return plant.measure()

    nominal, mismatched = alone(SYSTEMS.get("auv").make_model().params), alone(_auv_mismatch())
    a, b = AUVPlant(), AUVPlant(params=_auv_mismatch())
    with a, b:
        for plant in (a, b):
            plant.reset(np.zeros(3), np.array([0.3, 0.1, 0.05]))
        for _ in range(500):
            for plant in (a, b):
                plant.actuate(np.array([5.0, -3.0, 0.2]))
                plant.step()
        for got, want in ((a.measure(), nominal), (b.measure(), mismatched)):
            for x, y in zip(got, want, strict=True):
                np.testing.assert_array_equal(x, y)
    assert not np.array_equal(nominal[1], mismatched[1])


def test_a_python_force_falls_back_to_the_python_callback(c_available):
    """An external force C cannot call (a Python function) keeps the Python callback; a
    Sinusoids goes to C; both kinds registered at once still step each model right."""
    with AUVPlant(external_force=lambda t: (1.0, 0.0, 0.0)) as python, \
            AUVPlant(external_force=Sinusoids((1.0, 0.0, 0.0), (1e9, 1.0, 1.0))) as c:
        assert not python.native and c.native and callbacks.registered() == 2
        for plant in (python, c):
            plant.reset(np.zeros(3), np.zeros(3))
            for _ in range(200):
                plant.step()
        # 1 N along x in both (the sinusoid's period is so long that sin ~ 2 pi t / T is tiny):
        assert python.measure()[1][0] > 1e-3 and abs(c.measure()[1][0]) < 1e-6
    assert callbacks.registered() == 0


def test_without_a_compiler_the_auv_uses_python_and_says_so(tmp_path):
    import os
    import subprocess
    import sys

    code = ("from flatloops.plants.auv import AUVPlant\n"
            "p = AUVPlant(); q = AUVPlant()\n"
            "assert not p.native and not q.native\n")
    env = {**os.environ, "CC": "/nonexistent/cc", "FLATLOOPS_CACHE": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "C kernel 'hydrodynamics' unavailable" in lines[0], lines
