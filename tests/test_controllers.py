"""The four controllers: what each law is, against the others and against the Lyapunov argument."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from flatloops.controllers import CONTROLLERS, Setup, build_controller, matched_gains, resolve
from flatloops.errors import InvalidParameter
from flatloops.method import Gains, lyapunov_gain_condition
from flatloops.models import AUVModel
from flatloops.parameters.mjcf import asset_path
from flatloops.runner.case import run_case
from flatloops.runner.metrics import compute_metrics
from flatloops.runner.sim import simulate
from flatloops.systems import SYSTEMS
from flatloops.trajectories import Reference

ARM, AUV = SYSTEMS.get("arm"), SYSTEMS.get("auv")


def random_inputs(seed, n=3):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n), rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-2, 2, n), rng.uniform(-10, 10, n))


@pytest.mark.parametrize("seed", range(8))
def test_flatness_and_ctc_give_the_same_arm_torques(seed):
    model = ARM.make_model()
    gains = Gains.of([4.0, 6.0, 9.0], [15.0, 22.0, 30.0], 3)
    flat = build_controller("flatness", Setup.for_model(model, gains))
    ctc = build_controller("ctc", Setup.for_model(model, gains))
    q, dq, p, v, a = random_inputs(seed)
    ref = Reference(p, v, a)
    np.testing.assert_allclose(flat.step(0.0, q, dq, ref).u, ctc.step(0.0, q, dq, ref).u, rtol=1e-12,
                               atol=1e-10)


@pytest.mark.parametrize("system", ["arm", "auv"])
@pytest.mark.parametrize("seed", range(4))
def test_backstepping_differs_from_flatness_by_the_cross_term(system, seed):
    """u_bs - u_flat = -g^-1 R^T e13 exactly (same K1, K2); g^-1 from MuJoCo for the arm."""
    sys_ = SYSTEMS.get(system)
    model = sys_.make_model()
    gains = Gains.of(2.0, 3.0, 3)
    flat = build_controller("flatness", Setup.for_model(model, gains))
    bs = build_controller("backstepping", Setup.for_model(model, gains, match=False))
    x13, x46, p, v, a = random_inputs(seed)
    e13 = x13 - p
    if system == "arm":
        mj = mujoco.MjModel.from_xml_path(str(asset_path("planar_arm.xml")))
        data = mujoco.MjData(mj)
        data.qpos[:] = x13
        mujoco.mj_forward(mj, data)
        g_inv = np.zeros((3, 3))
        mujoco.mj_fullM(mj, data, g_inv)
        cross = g_inv @ e13
    else:
        c, s = np.cos(x13[2]), np.sin(x13[2])
        rt_e = np.array([c * e13[0] + s * e13[1], -s * e13[0] + c * e13[1], e13[2]])
        cross = np.array([model.params.Mu, model.params.Mv, model.params.Mr]) * rt_e
    ref = Reference(p, v, a)
    diff = bs.step(0.0, x13, x46, ref).u - flat.step(0.0, x13, x46, ref).u
    np.testing.assert_allclose(diff, -cross, atol=1e-10)


def test_matched_backstepping_gains_have_the_flatness_poles():
    gains = Gains.of([5.0, 1.0, 2.0], [20.0, 4.0, 0.7], 3)
    m = matched_gains(gains)
    # per axis, s^2 + (k1' + k2') s + k1' k2' + 1 must equal (s + k1)(s + k2)
    np.testing.assert_allclose(m.k1 + m.k2, gains.k1 + gains.k2)
    np.testing.assert_allclose(m.k1 * m.k2 + 1, gains.k1 * gains.k2)
    assert np.all(m.k1 > 0) and np.all(m.k2 > 0)
    with pytest.raises(InvalidParameter, match="needs k1 k2 > 1"):
        matched_gains(Gains.of(0.5, 1.0, 3))


def _run_from_high_e46(controller, k1, k2, system=ARM, number=1):
    """Start with e46 = e13 / (2 k2), where V' > 0 for the paper's law when 4 k1 k2 < 1."""
    plant = system.make_plant()
    with plant:
        traj = system.trajectory(number, plant)
        start = traj.sample(np.zeros(1))
        law = build_controller(controller, Setup.for_model(
            system.make_model(), Gains.of(k1, k2, 3),
            reference_start=Reference(start.p[0], start.v[0], start.a[0]), match=False))
        x13, _ = traj.initial_state()
        e = traj.start_offset
        run = simulate(plant, law, traj, 15.0, 1000.0, initial_state=(x13, -k1 * e + e / (2 * k2)))
    return compute_metrics(run, system.steady_after)


@pytest.mark.parametrize("k1, k2", [(0.2, 0.5), (0.3, 0.6), (5.0, 20.0), (0.1, 3.0)])
def test_backstepping_v_never_increases_for_any_positive_gains(k1, k2):
    metrics = _run_from_high_e46("backstepping", k1, k2)
    assert metrics.V_monotone, metrics.V_max_rise


def test_flatness_v_increases_when_4_k1_k2_is_below_one():
    """The paper's Eq. 46 drops e13.R e46: with k1 = 0.2, k2 = 0.5 (4 k1 k2 = 0.4) V rises."""
    gains = Gains.of(0.2, 0.5, 3)
    assert not lyapunov_gain_condition(gains)
    metrics = _run_from_high_e46("flatness", 0.2, 0.5)
    assert not metrics.V_monotone and metrics.V_max_rise > 1e-4
    assert _run_from_high_e46("flatness", 5.0, 20.0).V_monotone  # same start, 4 k1 k2 = 400


def test_backstepping_v_never_increases_on_the_auv():
    metrics = _run_from_high_e46("backstepping", 0.3, 0.5, AUV, 1)
    assert metrics.V_monotone


@pytest.mark.parametrize("system, controller", [(s, c) for s in ("arm", "auv") for c in CONTROLLERS.keys()
                                                if resolve(c).supports(s)])
def test_every_controller_tracks_and_stays_finite(system, controller):
    result = run_case(system, 3, duration=4.0, controller=controller)
    assert result.run.status == "ok"
    assert np.all(np.isfinite(result.run.u))
    if controller == "learned":  # flatness plus a residual that leaves a floor (docs/learned.md):
        # about 0.015 rad on the arm, 0.03 m on the AUV, whatever the start
        assert np.abs(result.run.e13[-1]).max() < 0.05
    elif controller != "pd":  # model-based: the flatness poles, so the error falls
        # by e^-(k1 t) = e^-4 on the AUV (k1 = 1/s, 4 s); flatness-i's integral pole -k0 = -k1
        # makes it a double pole, (1 + k1 t) e^-(k1 t) = 0.092
        fall = 0.1 if controller == "flatness-i" else 0.05
        assert np.abs(result.run.e13[-1]).max() < fall * np.abs(result.run.e13[0]).max()


def test_pd_uses_no_model_while_running():
    class Counting(AUVModel):
        calls = 0

        def input_for(self, *args):
            Counting.calls += 1
            return super().input_for(*args)

        def drift(self, *args):
            Counting.calls += 1
            return super().drift(*args)

    pd = build_controller("pd", Setup.for_model(Counting(), Gains.of(1.0, 4.0, 3)))
    x13, x46, p, v, a = random_inputs(0)
    pd.step(0.0, x13, x46, Reference(p, v, a))
    assert Counting.calls == 0
    np.testing.assert_allclose(np.diag(pd.m0), [AUV.make_model().params.Mu, AUV.make_model().params.Mv,
                                                AUV.make_model().params.Mr])
