"""The successive-loops law: computed-torque equivalence, rotation derivative, gain checks."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from flatloops.controllers import Setup, SuccessiveLoops
from flatloops.errors import InvalidParameter
from flatloops.method import Gains, lyapunov_gain_condition
from flatloops.method.kinematics import Identity, PlanarYaw
from flatloops.models import PinocchioArm
from flatloops.trajectories import Reference

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module")
def controller(arm_xml):
    gains = Gains.of([4.0, 6.0, 9.0], [15.0, 20.0, 30.0], 3)
    return SuccessiveLoops(Setup.for_model(PinocchioArm(arm_xml), gains))


@pytest.mark.parametrize("seed", range(10))
def test_equals_computed_torque_control(controller, arm_xml, seed):
    """u = M (a_d - Kd de - Kp e) + C with Kp = K1 K2, Kd = K1 + K2 (M, C from MuJoCo here)."""
    rng = np.random.default_rng(seed)
    q, dq = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3)
    p, v, a = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-3, 3, 3), rng.uniform(-20, 20, 3)
    model = mujoco.MjModel.from_xml_path(str(arm_xml))
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = q, dq
    mujoco.mj_forward(model, data)
    m = np.zeros((3, 3))
    mujoco.mj_fullM(model, data, m)
    k1, k2 = controller.gains.k1, controller.gains.k2
    ctc = m @ (a - (k1 + k2) * (dq - v) - k1 * k2 * (q - p)) + data.qfrc_bias
    out = controller.step(0.0, q, dq, Reference(p, v, a))
    np.testing.assert_allclose(out.u, ctc, atol=1e-9 * max(1.0, np.abs(ctc).max()), rtol=0)
    np.testing.assert_allclose(out.x46_star, v - k1 * (q - p))
    e13, e46 = q - p, dq - out.x46_star
    assert out.lyapunov == pytest.approx(0.5 * (e13 @ e13 + e46 @ e46))


@pytest.mark.parametrize("seed", range(5))
def test_planar_yaw_pull_back_derivative_matches_finite_difference(seed):
    """d/dt (R(psi)^T w) along psi' = r, w' = w_dot, against a central difference."""
    rng = np.random.default_rng(seed)
    x13, x46 = rng.normal(size=3), rng.normal(size=3)
    w, w_dot = rng.normal(size=3), rng.normal(size=3)
    yaw = PlanarYaw()
    _, analytic = yaw.pull_back(x13, x46, w, w_dot)
    h = 1e-6

    def pulled(dt):
        x = x13 + yaw.rate(x13, x46) * dt
        return yaw.matrix(x).T @ (w + w_dot * dt)

    np.testing.assert_allclose(analytic, (pulled(h) - pulled(-h)) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(yaw.rate(x13, x46), yaw.matrix(x13) @ x46)


def test_identity_stage1_passes_through():
    w, wd = np.arange(3.0), np.ones(3)
    assert Identity(3).pull_back(None, None, w, wd) == (w, wd)


def test_default_gains_satisfy_the_lyapunov_condition(arm):
    gains = Gains.of(arm.k1, arm.k2, arm.n)
    assert lyapunov_gain_condition(gains)
    assert not lyapunov_gain_condition(Gains.of(0.4, 0.5, 3))  # 4 * 0.4 * 0.5 = 0.8 < 1


@pytest.mark.parametrize(
    "k1, k2, message",
    [
        ([1, 2], 1, "k1 needs 3 entries (one per axis) or 1, got 2"),
        (1, [1, 0, 1], "k2 entries must be finite and > 0, got 0"),
        (-1, 1, "k1 entries must be finite and > 0, got -1"),
        (float("nan"), 1, "k1 entries must be finite and > 0, got nan"),
    ],
)
def test_gains_refuse_bad_values(k1, k2, message):
    with pytest.raises(InvalidParameter) as info:
        Gains.of(k1, k2, 3)
    assert str(info.value) == message


def test_gains_are_read_only():
    g = Gains.of(1, 2, 3)
    with pytest.raises(ValueError):
        g.k1[0] = 5
