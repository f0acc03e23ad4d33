"""The vector environment is the single environment N times, to the bit: against Gymnasium's own
SyncVectorEnv of single TrackingEnvs (an independent implementation of the batching and of the
autoreset), on every system, with noise, mismatch, a disturbance, saturation and bias."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

from flatloops.envs.tracking import TrackingEnv
from flatloops.envs.vector import TrackingVectorEnv
from flatloops.errors import InvalidParameter
from flatloops.systems import SYSTEMS

#: per system: copies (trajectory, scenario) mixing what changes a copy's plant and noise
COPIES = [(1, "noise"), (3, "mismatch+noise"), (5, "disturbance"), (2, "bias")]
#: copies with actuator limits (SyncVectorEnv needs one action space for all its copies)
SATURATED = [(3, "saturation"), (6, "saturation+noise"), (8, "saturation+mismatch")]
DURATION = 0.02  # 21 control instants: 50 steps cross two autoresets


def _same(a, b, where: str) -> None:
    """Equal to the bit, NaN equal to NaN, through the dicts and object arrays of infos."""
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), (where, sorted(a), sorted(b))
        for key in a:
            _same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert isinstance(b, np.ndarray) and a.shape == b.shape, where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert isinstance(b, np.ndarray) and a.dtype == b.dtype, (where, a, b)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), (where, a, b)
    elif isinstance(a, (float, np.floating)):
        assert np.array_equal(a, b, equal_nan=True), (where, a, b)
    else:
        assert a == b, (where, a, b)


def _pair(system: str, copies, duration: float = DURATION):
    name = SYSTEMS.get(system).env_name
    vector = gym.make_vec(f"flatloops/{name}-v0", num_envs=len(copies),
                          vectorization_mode="vector_entry_point", trajectory=[c[0] for c in copies],
                          scenario=[c[1] for c in copies], seed=3, duration=duration)
    sync = SyncVectorEnv([lambda c=c, i=i: TrackingEnv(system, c[0], c[1], 3 + i, duration)
                          for i, c in enumerate(copies)])
    return vector, sync


def _drive(vector, sync, steps: int, scale: float, seed: int = 0) -> dict:
    """Step both with the same random actions; check every output; count what happened."""
    _same(vector.reset(seed=11), sync.reset(seed=11), "reset")
    rng = np.random.default_rng(seed)
    bound = np.where(np.isfinite(vector.action_space.high), vector.action_space.high, 1.0)
    seen = {"truncated": 0, "terminated": 0}
    for k in range(steps):
        actions = scale * bound * rng.uniform(-1, 1, size=vector.action_space.shape)
        got, want = vector.step(actions), sync.step(actions)
        for name, a, b in zip(("obs", "reward", "terminated", "truncated", "info"), got, want, strict=True):
            _same(a, b, f"step {k} {name}")
        seen["truncated"] += int(got[3].sum())
        seen["terminated"] += int(got[2].sum())
    return seen


@pytest.mark.floors  # a smoke test at the declared lowest versions too
@pytest.mark.parametrize("system", list(SYSTEMS.keys()))
def test_each_copy_is_the_single_environment_to_the_bit_autoreset_included(system):
    vector, sync = _pair(system, COPIES)
    assert isinstance(vector.unwrapped, TrackingVectorEnv)
    seen = _drive(vector, sync, 50, 0.05)
    assert seen["truncated"] == 2 * len(COPIES)  # every copy through two ends of its trajectory
    vector.close()
    sync.close()


@pytest.mark.parametrize("system", ["arm", "panda", "rov"])
def test_saturated_copies_are_the_single_environment_to_the_bit(system):
    vector, sync = _pair(system, SATURATED)
    assert np.isfinite(vector.action_space.high).all()
    _drive(vector, sync, 30, 1.5)  # beyond the limits: MuJoCo clamps, in both
    vector.close()
    sync.close()


def test_a_copy_that_diverges_resets_alone_and_the_others_go_on():
    vector, sync = _pair("arm", [(3, "nominal"), (4, "noise")], duration=0.05)
    _same(vector.reset(seed=2), sync.reset(seed=2), "reset")
    actions = np.zeros((2, 3))
    for k in range(80):
        actions[0] = 1e9 if k in (5, 30) else 0.0  # copy 0 runs away twice, copy 1 tracks on
        got, want = vector.step(actions), sync.step(actions)
        for name, a, b in zip(("obs", "reward", "terminated", "truncated", "info"), got, want, strict=True):
            _same(a, b, f"step {k} {name}")
        if k == 6:  # copy 0 began again, in a batch of its own; copy 1 goes on in the first
            assert sorted(len(g.episode.active) for g in vector.unwrapped._groups) == [1, 1]
        if k in (5, 30):
            assert got[2].tolist() == [True, False]
            assert got[4]["status"][0] == "diverged" and "ran away" in got[4]["failure"][0]


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_copies_in_the_real_loop_are_the_single_environment_to_the_bit(system):
    vector, sync = _pair(system, [(3, "real"), (4, "real"), (5, "real")])
    _drive(vector, sync, 30, 0.5)
    vector.close()
    sync.close()
    from flatloops.plants import callbacks

    before = callbacks.registered()
    with pytest.raises(InvalidParameter, match="other actuators"):
        TrackingVectorEnv(2, system, 3, ["real", "nominal"])
    assert callbacks.registered() == before  # the refused copies' plants were closed (the AUV's callback)


def test_the_copies_must_share_their_control_instants():
    with pytest.raises(InvalidParameter, match="slow"):
        TrackingVectorEnv(2, "arm", 3, ["nominal", "slow"])
    with pytest.raises(InvalidParameter, match="one value or 3"):
        TrackingVectorEnv(3, "arm", [1, 2], "nominal")
    env = TrackingVectorEnv(2, "arm", 3, "nominal", duration=0.01)
    env.reset(seed=0)
    with pytest.raises(InvalidParameter, match=r"shape \(2, 3\)"):
        env.step(np.zeros(3))
    env.close()


def test_copies_that_cannot_batch_step_through_their_own_environment(monkeypatch):
    """Where a batch cannot run (a passive callback in Python), the copies step one by one through
    their single environments: the same outputs."""
    from flatloops.envs import vector as vector_module

    monkeypatch.setattr(vector_module, "batchable", lambda plants: False)
    vector, sync = _pair("auv", COPIES[:2])
    _drive(vector, sync, 45, 0.05)
    assert all(isinstance(g, vector_module._OneByOne) for g in vector.unwrapped._groups)
    vector.close()
    sync.close()


def test_perf_measures_the_vector_environment_against_sync_and_reacher(capsys):
    from bench.perf_envs import measure_envs, print_envs

    print_envs("arm", 1, num_envs=3, steps=20)  # what perf --envs prints (its import was once lost)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "environments (arm, 3 copies, trajectory 3, copy-steps per second, best of 1):"
    assert [line.split()[0] for line in lines[1:]] == ["TrackingVectorEnv", "SyncVectorEnv", "physics",
                                                       "Reacher-v5"]
    rates = measure_envs("arm", num_envs=3, steps=20, repeat=1)
    assert rates.keys() == {"vector", "sync", "reacher", "floor"}
    assert rates["vector"] > 0 and rates["sync"] > 0  # figures, not a timed target (bench perf --envs)
    assert rates["floor"] > rates["vector"]  # the bare physics on one thread: no environment beats it
    assert rates["reacher"] is None or rates["reacher"] > 0  # None without imageio (Gymnasium's MuJoCo extra)
