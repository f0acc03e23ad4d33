"""Reference trajectories: analytic derivatives against finite differences, and their contracts."""

from __future__ import annotations

import numpy as np
import pytest

from flatloops.errors import DuplicateName, UnknownName
from flatloops.plants import ArmPlant
from flatloops.registry import Registry
from flatloops.systems import SYSTEMS
from flatloops.trajectories import smootherstep
from flatloops.trajectories.arm import TaskSpaceCircle

CASES = [(system, n) for system in ("arm", "auv", "ur5", "panda", "rov") for n in range(1, 9)]


@pytest.fixture(scope="module")
def plant():
    return ArmPlant()


def build(number, plant, system="arm"):
    return SYSTEMS.get(system).make_trajectory(SYSTEMS.get(system).trajectories.get(number), plant)


@pytest.mark.parametrize("system", ["arm", "auv", "ur5", "panda", "rov"])
def test_there_are_eight_numbered_with_distinct_purposes(plant, system):
    assert SYSTEMS.get(system).trajectories.keys() == list(range(1, 9))
    trajs = [build(n, plant, system) for n in range(1, 9)]
    purposes = [t.purpose for t in trajs]
    assert len(set(purposes)) == 8 and all(len(p) > 20 for p in purposes)
    assert [t.number for t in trajs] == list(range(1, 9))


@pytest.mark.parametrize("system, number", CASES)
def test_analytic_derivatives_match_finite_differences(plant, system, number):
    traj = build(number, plant, system)
    duration = SYSTEMS.get(system).duration
    t = np.linspace(0.0, 1.2 * duration, 4801) + 1e-3  # includes the waypoint joins
    h = 1e-6
    mid, plus, minus = traj.sample(t), traj.sample(t + h), traj.sample(t - h)
    fd_v = (plus.p - minus.p) / (2 * h)
    fd_a = (plus.v - minus.v) / (2 * h)
    scale_v = max(1.0, np.abs(mid.v).max())
    scale_a = max(1.0, np.abs(mid.a).max())
    np.testing.assert_allclose(mid.v, fd_v, atol=1e-6 * scale_v, rtol=0)
    np.testing.assert_allclose(mid.a, fd_a, atol=1e-6 * scale_a, rtol=0)


@pytest.mark.parametrize("system, number", CASES)
def test_starts_off_the_reference_at_rest(plant, system, number):
    traj = build(number, plant, system)
    x13, x46 = traj.initial_state()
    assert np.abs(x13 - traj.sample(np.zeros(1)).p[0]).max() >= 0.1
    assert np.all(x46 == 0)


def test_task_space_circle_puts_the_end_effector_on_the_circle(plant):
    """Closed-form IK checked by MuJoCo's forward kinematics of the same MJCF."""
    traj = build(8, plant)
    t = np.linspace(0, 4, 50)
    tip = plant.chain_points(traj.sample(t).p)[:, -1]
    xi, _, _ = traj.task(t)
    np.testing.assert_allclose(tip[:, :2], xi[:, :2], atol=1e-12)
    np.testing.assert_allclose(np.sum(traj.sample(t).p, axis=1), TaskSpaceCircle.HAND_ANGLE, atol=1e-12)


@pytest.mark.parametrize("number", [5, 8])
def test_waypoint_references_pass_their_poses_and_keep_the_heading_continuous(number):
    traj = SYSTEMS.get("auv").trajectories.get(number)()
    ends = np.concatenate([[0.0], np.cumsum(traj.durations)])
    ref = traj.sample(ends)
    lap = ref.p[-1] - ref.p[0]
    np.testing.assert_allclose(ref.p[:-1], traj.poses, atol=1e-12)
    np.testing.assert_allclose(lap, traj.lap_shift, atol=1e-12)
    np.testing.assert_allclose(ref.v, 0.0, atol=1e-12)  # C2 stops at each pose
    dense = traj.sample(np.linspace(0, 3 * ends[-1], 20001)).p[:, 2]
    assert np.abs(np.diff(dense)).max() < 0.01  # no wrap-around jump


def test_smootherstep_is_c2_at_both_ends():
    s, ds, dds = smootherstep(np.array([0.0, 1.0, 0.5, -1.0, 2.0]))
    np.testing.assert_allclose(s, [0, 1, 0.5, 0, 1])
    np.testing.assert_allclose(ds[:2], 0)
    np.testing.assert_allclose(dds[:2], 0)


def test_registry_refuses_duplicates_and_lists_known_names():
    reg: Registry = Registry("widget")
    reg.register("a", 1)
    with pytest.raises(DuplicateName, match="widget 'a' is registered already"):
        reg.register("a", 2)
    with pytest.raises(UnknownName) as info:
        reg.get("b")
    assert str(info.value) == "unknown widget 'b'; known: a"


@pytest.mark.parametrize("system", ["arm", "auv", "ur5", "panda", "rov"])
def test_a_sampled_reference_is_the_fresh_sample_shared_between_equal_trajectories(plant, system):
    from flatloops.trajectories import sampled

    t = np.linspace(0.0, 2.0, 2001)
    assert sampled.sampled(build(3, plant, system), t) is not sampled.sampled(build(3, plant, system), t)
    cached = [sampled._key(sampled._attributes(build(n, plant, system))) is not None for n in range(1, 9)]
    assert sum(cached) >= 2  # the cache does serve this system's trajectories
    with sampled.sharing():  # shared only within this block
        _shared_within(sampled, plant, system, t)


def _shared_within(sampled, plant, system, t):
    for number in range(1, 9):
        first = sampled.sampled(build(number, plant, system), t)
        fresh = build(number, plant, system).sample(t)
        assert all(np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(first, fresh, strict=True))
        again = sampled.sampled(build(number, plant, system), t.copy())
        if sampled._key(sampled._attributes(build(number, plant, system))) is None:  # not cached
            assert again is not first
            continue
        assert again is first and not any(f.flags.writeable for f in first)
        with pytest.raises(ValueError):
            first.p[0, 0] = 1.0


def test_sampled_tells_trajectories_and_instants_apart_and_keeps_the_latest():
    from flatloops.trajectories import sampled
    from flatloops.trajectories.arm import Sinusoids

    t = np.linspace(0.0, 1.0, 101)
    with sampled.sharing():
        _told_apart(sampled, Sinusoids, t)


def _told_apart(sampled, Sinusoids, t):
    base = sampled.sampled(Sinusoids([0.1, 0.2, 0.3], 0.4, 1.0), t)
    other = sampled.sampled(Sinusoids([0.1, 0.2, 0.3], 0.4, 1.5), t)  # another frequency
    assert not np.array_equal(base.p, other.p)
    assert np.array_equal(other.p, Sinusoids([0.1, 0.2, 0.3], 0.4, 1.5).sample(t).p)
    later = sampled.sampled(Sinusoids([0.1, 0.2, 0.3], 0.4, 1.0), t + 0.5)  # other instants
    assert np.array_equal(later.p, Sinusoids([0.1, 0.2, 0.3], 0.4, 1.0).sample(t + 0.5).p)
    # a number is its bits: -0.0 and 0.0 are not one key (they can give samples of other signs)
    plus = sampled.sampled(Sinusoids(0.0, 1.0, 0.0, phase=0.0), np.zeros(1))
    assert sampled.sampled(Sinusoids(0.0, 1.0, 0.0, phase=-0.0), np.zeros(1)) is not plus
    assert sampled._key({"x": -0.0}) != sampled._key({"x": 0.0})
    for i in range(sampled.KEPT):  # as many others: the first is no longer kept
        sampled.sampled(Sinusoids(0.0, 0.1 + i, 1.0), t)
    assert sampled.sampled(Sinusoids([0.1, 0.2, 0.3], 0.4, 1.0), t) is not base


def test_sampled_follows_a_class_constant_and_forgets_after_its_block(monkeypatch):
    """A class attribute is part of the key (the ROV's pitch test patches one), and nothing is
    kept after the sharing block."""
    from flatloops.trajectories import sampled
    from flatloops.trajectories.arm import FastSinusoids

    t = np.linspace(0.0, 1.0, 11)
    with sampled.sharing():
        first = sampled.sampled(FastSinusoids(), t)
        monkeypatch.setattr(FastSinusoids, "LABEL", "patched", raising=False)  # a class constant
        assert sampled.sampled(FastSinusoids(), t) is not first
    with sampled.sharing():
        assert sampled.sampled(FastSinusoids(), t) is not first  # a new block: sampled anew
