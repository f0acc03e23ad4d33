"""The Gymnasium environments: conformance (Gymnasium's own checker) and that driving one with a
flatloops controller is the benchmark run of that case."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import flatloops  # noqa: F401  (registers flatloops/<System>-v0)
from flatloops.controllers import build_controller
from flatloops.errors import InvalidParameter
from flatloops.runner.case import run_case
from flatloops.trajectories import Reference
from flatloops.trajectories.base import Reference4

IDS = {"arm": "flatloops/Arm-v0", "auv": "flatloops/AUV-v0", "ur5": "flatloops/UR5-v0",
       "panda": "flatloops/Panda-v0", "flexarm": "flatloops/FlexArm-v0",
       "flexarm-stiff": "flatloops/FlexArmStiff-v0", "rov": "flatloops/ROV-v0"}
DIAGNOSTIC = {"rms_e46", "max_e46", "final_V", "V_floor", "V_monotone", "V_max_rise"}


@pytest.mark.floors  # a smoke test at the declared lowest versions too
@pytest.mark.parametrize("system", IDS)
def test_check_env_passes(system):
    env = gym.make(IDS[system], trajectory=3, scenario="noise", seed=0, duration=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded Box warnings: the plants have no limits there
        check_env(env.unwrapped, skip_render_check=True)
    n = env.unwrapped.system.n
    n_state = len(env.unwrapped.system.x13_labels)
    fields = 5 if env.unwrapped.system.stages == 4 else 3
    inputs = len(env.unwrapped.system.u_labels)  # n, or the ROV's 8 thrusters
    assert env.observation_space.shape == (2 * n_state + fields * n,) and env.action_space.shape == (inputs,)
    env.close()


def drive(env_id: str, controller: str = "flatness", **kwargs):
    """Run one episode of ``env_id`` with a flatloops controller; the last step's info."""
    env = gym.make(env_id, **kwargs)
    law = build_controller(controller, env.unwrapped.controller_setup())
    obs, info = env.reset()
    system = env.unwrapped.system
    n, n_state = system.n, len(system.x13_labels)
    rewards, steps = [], 0
    while True:
        x13, x46 = obs[:n_state], obs[n_state:2 * n_state]
        fields = obs[2 * n_state:].reshape(-1, n)
        ref = Reference(*fields) if len(fields) == 3 else Reference4(*fields)
        u = law.step(info["t"], x13, x46, ref).u
        obs, reward, terminated, truncated, info = env.step(u)
        rewards.append(reward)
        steps += 1
        if terminated or truncated:
            env.close()
            return info, np.array(rewards), steps, terminated


@pytest.mark.parametrize("system, scenario, controller", [
    ("arm", "nominal", "flatness"), ("arm", "slow", "flatness"), ("auv", "noise", "flatness"),
    ("ur5", "mismatch", "backstepping"), ("panda", "saturation", "pd"), ("flexarm", "noise", "flatness"),
    ("flexarm-stiff", "nominal", "flat-ff-pd"), ("panda", "real", "flatness-dob"),
    ("auv", "actuators", "flatness")])
def test_the_environment_driven_by_a_controller_is_the_benchmark_run(system, scenario, controller):
    info, rewards, steps, terminated = drive(IDS[system], controller, trajectory=3, scenario=scenario,
                                             seed=1, duration=2.0)
    bench = run_case(system, 3, 2.0, controller=controller, scenarios=(scenario,), seed=1)
    assert not terminated and steps == len(bench.run.t)
    expected = bench.metrics.as_dict()
    env_metrics = info["metrics"]
    assert {k: v for k, v in env_metrics.items() if k not in DIAGNOSTIC} == \
        {k: v for k, v in expected.items() if k not in DIAGNOSTIC}  # bitwise
    assert all(env_metrics[k] is None for k in DIAGNOSTIC)  # the env is given u only
    # the reward is minus the squared true error and the effort at each instant
    u = bench.run.u
    expected_rewards = -(np.sum(bench.run.e13**2, axis=1) + 1e-6 * np.sum(u**2, axis=1))
    np.testing.assert_allclose(rewards, expected_rewards, rtol=1e-13, atol=0)


def test_divergence_terminates_and_seeds_select_the_noise():
    env = gym.make(IDS["arm"], trajectory=1, duration=1.0)
    env.reset()
    _, _, terminated, truncated, info = env.step(np.full(3, 1e9))
    assert terminated and not truncated and "ran away" in info["failure"]
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(3))
    noisy = gym.make(IDS["auv"], trajectory=1, scenario="noise", duration=1.0, seed=4)
    first, _ = noisy.reset()
    again, _ = noisy.reset(seed=4)
    other, _ = noisy.reset(seed=5)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    env.close()
    noisy.close()  # the AUV's plant holds MuJoCo's passive-callback slot until closed


def test_bad_arguments_are_refused():
    with pytest.raises(InvalidParameter, match="seed must be"):
        gym.make(IDS["arm"], seed=-1)
    with pytest.raises(KeyError, match="unknown scenario 'windy'"):
        gym.make(IDS["arm"], scenario="windy")
    with pytest.raises(KeyError, match="unknown arm trajectory 9"):
        gym.make(IDS["arm"], trajectory=9)


def test_saturation_bounds_the_action_space_at_the_plant_limits():
    env = gym.make(IDS["arm"], scenario="saturation", duration=0.1)
    np.testing.assert_array_equal(env.action_space.high, [10.0, 5.0, 1.5])
    env.close()
    env = gym.make(IDS["arm"], duration=0.1)
    assert np.all(np.isinf(env.action_space.high))
    env.close()
