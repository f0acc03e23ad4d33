"""The ``learned`` controller: its NumPy inference against the training library's actions, the
residual it adds to flatness, and its training environment against the benchmark's runs."""

import dataclasses
import importlib.util
import json

import numpy as np
import pytest

from bench.cli import main
from flatloops.controllers import Setup, SuccessiveLoops
from flatloops.controllers.learned import SYSTEMS, LearnedResidual, policy_for, policy_path
from flatloops.controllers.policy import Policy, load_policy
from flatloops.envs.residual import ResidualEnv
from flatloops.envs.tracking import TrackingEnv
from flatloops.errors import InvalidParameter
from flatloops.runner import evaluate
from flatloops.runner.case import run_case
from flatloops.trajectories.base import Reference


def _policy(weights, biases, scale=(2.0, 1.0, 0.3), mean=None, var=None, period=0.01, angles=(0, 1, 2)):
    weights = tuple(np.asarray(w, np.float32) for w in weights)
    size = weights[0].shape[0]
    return Policy(weights, tuple(np.asarray(b, np.float32) for b in biases),
                  np.zeros(size) if mean is None else np.asarray(mean, float),
                  np.ones(size) if var is None else np.asarray(var, float), 10.0, 1e-8,
                  np.asarray(scale, float), period, angles)


@pytest.mark.parametrize("system", SYSTEMS)
def test_numpy_inference_equals_the_training_librarys_actions(system):
    """The committed file's observations (met on the held-out case) and the actions sbx-rl's
    PPO gave for them at export: NumPy gives the same (float32 round-off)."""
    policy = policy_for(system)
    pairs = len(policy.check_obs)
    assert pairs >= 50 and policy.check_actions.shape == (pairs, policy.actions)
    assert np.ptp(policy.check_actions, axis=0).min() > 0.05  # a policy that acts, not a constant
    np.testing.assert_allclose(policy(policy.check_obs), policy.check_actions, rtol=0, atol=2e-5)
    assert policy.meta["seed"] == 0 and policy.meta["decisions"] > 0 and policy.meta["wall_time_s"] > 0


def test_inference_is_the_closed_form_of_a_one_layer_policy():
    """Normalise, affine, clip, by hand: (o - m) / sqrt(v + eps), W, b, clip to [-1, 1]."""
    w = np.array([[0.5, 0.0, 2.0], [0.0, -1.0, 0.0]])
    policy = _policy([w], [[0.1, 0.0, -0.2]], mean=[1.0, -2.0], var=[4.0, 0.25])
    obs = np.array([[3.0, -1.0], [1.0, -2.0], [-9.0, 0.0]], np.float32)
    normalised = np.clip((obs - [1.0, -2.0]) / np.sqrt(np.array([4.0, 0.25]) + 1e-8), -10, 10)
    expected = np.clip(normalised @ w + [0.1, 0.0, -0.2], -1, 1)
    np.testing.assert_allclose(policy(obs), expected, rtol=1e-6)
    hidden = _policy([np.eye(2), w], [np.zeros(2), [0.1, 0.0, -0.2]], mean=[1.0, -2.0], var=[4.0, 0.25])
    np.testing.assert_allclose(hidden(obs), np.clip(np.tanh(normalised) @ w + [0.1, 0.0, -0.2], -1, 1),
                               rtol=1e-6)


def test_a_zero_residual_is_flatness_to_the_bit():
    """A policy whose last layer is zero adds nothing: the rows are flatness's."""
    size = 18
    zero = _policy([np.ones((size, 4)), np.zeros((4, 3))], [np.zeros(4), np.zeros(3)])
    learned, = evaluate(lambda setup: LearnedResidual(setup, policy=zero), "arm", [3], "mismatch",
                        duration=1.0)
    flat, = evaluate("flatness", "arm", [3], "mismatch", duration=1.0)
    assert learned["metrics"] == flat["metrics"]


def test_the_residual_is_scale_times_the_action_held_for_the_decision_period():
    """With a policy that counts its calls, the residual steps once every 10 instants at 1 kHz
    (0.01 s), every instant at 100 Hz, and u - u_flatness is scale * action exactly."""

    class Counting:
        scale, decision_period, angle_axes = np.array([2.0, 1.0, 0.3]), 0.01, (0, 1, 2)
        calls = 0

        def __call__(self, obs):
            Counting.calls += 1
            return np.full(3, 0.1 * (Counting.calls % 7))

    result = run_case("arm", 3, duration=0.1, controller=lambda s: LearnedResidual(s, policy=Counting()))
    assert Counting.calls == 11  # instants 0, 10, ..., 100
    flat = SuccessiveLoops(Setup.of("arm"))
    residual = result.run.estimates["residual"]
    for k in (0, 9, 10, 55, 100):
        action = 0.1 * ((k // 10 + 1) % 7)
        np.testing.assert_array_equal(residual[k], Counting.scale * action)
    x13, x46 = result.run.x13[37], result.run.x46[37]
    reference = TrackingEnv("arm", 3, duration=0.1).case.reference
    ref = Reference(reference.p[37], reference.v[37], reference.a[37])
    assert np.array_equal(ref.p, result.run.x13_ref[37])
    np.testing.assert_allclose(result.run.u[37], np.asarray(flat.step(0.0, x13, x46, ref).u) + residual[37],
                               rtol=1e-12)
    assert LearnedResidual(Setup.of("arm", rate=100.0), policy=Counting()).skip == 1


@pytest.mark.parametrize("system", SYSTEMS)
def test_the_training_environment_is_the_benchmarks_run_of_the_controller(system):
    """Driving ResidualEnv with the committed policy gives bitwise the benchmark's metrics of
    ``learned`` on the same case: what was trained is what runs."""
    policy = policy_for(system)
    duration = 2.0
    with ResidualEnv(system, [(3, "noise")], policy.scale, policy.decision_period, policy.angle_axes,
                     duration=duration) as env:
        obs, _ = env.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            done = terminated or truncated
    row, = evaluate("learned", system, [3], "noise", duration=duration)
    assert info["metrics"] == row["metrics"]


def test_with_a_memory_the_training_environment_is_still_the_benchmarks_run():
    """A policy that observes the error's leaky integral (``memory``, 0.5 s here): the
    environment's observations carry it as the controller computes it, to the bit."""
    rng = np.random.default_rng(0)
    policy = _policy([rng.normal(size=(21, 8)), rng.normal(size=(8, 3))], [np.zeros(8), np.zeros(3)],
                     scale=(0.5, 0.2, 0.1))
    policy = dataclasses.replace(policy, memory=0.5)
    with ResidualEnv("arm", [(2, "mismatch")], policy.scale, policy.decision_period, policy.angle_axes,
                     duration=1.0, memory=0.5) as env:
        obs, _ = env.reset()
        assert obs.shape == (21,)  # the 18 of the committed policies and z
        done, seen = False, []
        while not done:
            seen.append(obs)
            obs, _, terminated, truncated, info = env.step(policy(obs))
            done = terminated or truncated
    assert np.abs(np.array(seen)[:, -3:]).max() > 1e-4  # the integral moved
    row, = evaluate(lambda setup: LearnedResidual(setup, policy=policy), "arm", [2], "mismatch", duration=1.0)
    assert info["metrics"] == row["metrics"]


def test_a_policy_file_round_trips_and_bad_files_are_one_line(tmp_path):
    policy = _policy([np.ones((18, 4)), np.ones((4, 3))], [np.zeros(4), np.zeros(3)])
    path = policy.save(tmp_path / "p.npz")
    again = load_policy(path)
    assert [w.tolist() for w in again.weights] == [w.tolist() for w in policy.weights]
    assert again.angle_axes == (0, 1, 2) and again.decision_period == 0.01
    with pytest.raises(InvalidParameter, match="no policy file"):
        load_policy(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(InvalidParameter, match="not readable"):
        load_policy(tmp_path / "junk.npz")
    with pytest.raises(InvalidParameter, match="do not chain"):
        _policy([np.ones((18, 4)), np.ones((5, 3))], [np.zeros(4), np.zeros(3)])
    with pytest.raises(InvalidParameter, match="scale has shape"):
        _policy([np.ones((18, 3))], [np.zeros(3)], scale=(1.0, 2.0))


def test_the_training_environment_closes_its_plants():
    from flatloops.plants import callbacks

    before = callbacks.registered()
    with ResidualEnv("auv", [(3, "nominal"), (4, "mismatch")], (10.0, 3.0, 0.1), 0.05, (2,),
                     duration=0.2) as env:
        for _ in range(2):
            env.reset()
        assert callbacks.registered() == before + 2  # one AUV plant per case begun
    assert callbacks.registered() == before


def test_learned_runs_on_the_arm_and_the_auv_only():
    with pytest.raises(InvalidParameter, match="supports arm, auv"):
        evaluate("learned", "ur5", [3])
    assert all(policy_path(s).is_file() for s in SYSTEMS)


@pytest.mark.skipif(importlib.util.find_spec("sbx") is not None, reason="sbx-rl is installed here")
def test_learn_without_the_extra_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["learn", "--system", "arm", "--out", str(tmp_path / "p.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'flatloops[learn]' in err
    assert not (tmp_path / "p.npz").exists()


@pytest.mark.skipif(importlib.util.find_spec("sbx") is None, reason="needs sbx-rl (the learn extra)")
def test_learn_writes_a_policy_whose_numpy_inference_is_the_librarys(tmp_path, capsys):
    assert main(["learn", "--system", "arm", "--steps", "2048", "--out", str(tmp_path / "p.npz")]) == 0
    policy = load_policy(tmp_path / "p.npz")
    np.testing.assert_allclose(policy(policy.check_obs), policy.check_actions, rtol=0, atol=2e-5)
    assert policy.meta["decisions"] == 2048
    assert "held out" in capsys.readouterr().out
    json.dumps(policy.meta)
