"""UR5 and Panda from example-robot-data: the conversion, the model against MuJoCo, tracking."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from bench.thresholds import violations
from conftest import run_bench
from flatloops.controllers import Setup, SuccessiveLoops
from flatloops.errors import InvalidParameter, UnknownName
from flatloops.method import Gains
from flatloops.models import PinocchioArm
from flatloops.parameters.robots import joint_limits, robot_urdf, urdf_path
from flatloops.runner.case import check_joint_limits
from flatloops.runner.sim import simulate
from flatloops.systems import SYSTEMS
from flatloops.trajectories.joint_space import MARGIN, Regulation, SlowSinusoids

ROBOT_NAMES = ["ur5", "panda"]


@pytest.fixture(scope="module", params=ROBOT_NAMES)
def robot(request):
    system = SYSTEMS.get(request.param)
    return request.param, system, system.make_plant(), system.make_model()


def test_conversion_keeps_every_inertial_and_drops_meshes():
    for name in ROBOT_NAMES:
        original = ET.parse(urdf_path(name)).getroot()
        converted = ET.fromstring(robot_urdf(name))
        assert len(converted.findall("link/inertial")) == len(original.findall("link/inertial"))
        for a, b in zip(original.findall("link/inertial"), converted.findall("link/inertial"), strict=True):
            assert ET.tostring(a) == ET.tostring(b)
        assert not converted.findall(".//visual") and not converted.findall(".//collision")
        assert "filename" not in robot_urdf(name) and "<dynamics" not in robot_urdf(name)
    assert len(joint_limits("panda").names) == 7  # fingers locked
    assert len(joint_limits("ur5").names) == 6


def test_plant_keeps_joint_limits_efforts_and_no_damping(robot):
    name, system, plant, _ = robot
    limits = joint_limits(name)
    m = plant.model
    bounds = np.column_stack([limits.lower, limits.upper])
    np.testing.assert_array_equal(m.jnt_range[plant.qpos_index], bounds)
    np.testing.assert_array_equal(m.actuator_ctrlrange[:, 1], limits.effort)
    assert np.all(m.dof_damping == 0) and np.all(m.dof_armature == 0) and np.all(m.dof_frictionloss == 0)
    assert plant.integrator == "RK4" and m.opt.gravity[2] == pytest.approx(-9.81)


def _random_states(name, count, seed=0):
    limits = joint_limits(name)
    rng = np.random.default_rng(seed)
    low, high = np.maximum(limits.lower, -np.pi), np.minimum(limits.upper, np.pi)
    return [(rng.uniform(low, high), rng.normal(size=len(low))) for _ in range(count)]


def _mujoco_dynamics(model, data, q, dq):
    data.qpos[:], data.qvel[:] = q, dq
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    return full, data.qfrc_bias.copy()


def test_mujoco_and_pinocchio_agree_with_gravity_at_50_states(robot):
    name, _, plant, model = robot
    data = mujoco.MjData(plant.model)
    for q, dq in _random_states(name, 50):
        full, bias = _mujoco_dynamics(plant.model, data, q, dq)
        np.testing.assert_allclose(model.mass_matrix(q), full, atol=1e-9, rtol=0)
        np.testing.assert_allclose(model.bias(q, dq), bias, atol=1e-9, rtol=0)
    assert np.abs(bias).max() > 1.0  # gravity is in it


def test_a_changed_link_mass_breaks_the_agreement(robot):
    name, system, _, model = robot
    plant = system.make_plant()
    plant.model.body_mass[3] *= 1.1
    data = mujoco.MjData(plant.model)
    q, dq = _random_states(name, 1, seed=1)[0]
    full, bias = _mujoco_dynamics(plant.model, data, q, dq)
    assert np.abs(bias - model.bias(q, dq)).max() > 1e-2


@pytest.mark.parametrize("name", ROBOT_NAMES)
@pytest.mark.parametrize("number", range(1, 9))
def test_tracks_within_thresholds_and_limits(nominal_robot_runs, name, number):
    result = nominal_robot_runs[(name, number)]
    assert violations(result.metrics, name, number) == []
    limits = joint_limits(name)
    assert np.all(np.array(result.metrics.peak_u) <= limits.effort)  # within the torque limits
    ref = result.trajectory.sample(np.arange(0, 20, 1e-3)).p  # twice the run, with margin
    assert np.all(ref >= limits.lower + MARGIN) and np.all(ref <= limits.upper - MARGIN)
    assert result.metrics.V_monotone


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_e13_decays_at_rate_k1(name):
    system = SYSTEMS.get(name)
    n = len(system.k1)
    k1 = np.linspace(3.0, 8.0, n)
    with system.make_plant() as plant:
        traj = system.trajectory(1, plant)
        law = SuccessiveLoops(Setup.for_model(system.make_model(), Gains.of(k1, 40.0, n)))
        run = simulate(plant, law, traj, 3.0, 1000.0)
    for i in range(n):
        e = np.abs(run.e13[:, i])
        use = (run.t > 0.3) & (run.t < 2.5) & (e > 1e-6)
        rate = -np.polyfit(run.t[use], np.log(e[use]), 1)[0]
        assert rate == pytest.approx(k1[i], rel=0.10)


GRAVITY_FACTOR = 100


def test_gravity_matters_on_ur5():
    """With G left out of the controller's model the UR5's error grows more than 100x."""
    system = SYSTEMS.get("ur5")
    errors = []
    for gravity in (True, False):
        with system.make_plant() as plant:
            traj = system.trajectory(3, plant)
            law = SuccessiveLoops(Setup.for_model(PinocchioArm(urdf=robot_urdf("ur5"), gravity=gravity),
                                                  Gains.of(system.k1, system.k2, 6)))
            run = simulate(plant, law, traj, 6.0, 1000.0)
        errors.append(np.sqrt(np.mean(run.e13[run.t >= 3.0] ** 2)))
    assert errors[1] > GRAVITY_FACTOR * errors[0]


def test_unknown_robot_lists_the_known_ones(tmp_path):
    with pytest.raises(UnknownName, match="unknown robot 'ur10'; known: ur5, panda"):
        urdf_path("ur10")
    proc = run_bench("ur10", "--traj", "3", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("bench: error: unknown system or command 'ur10'; known: arm, auv, ur5, "
                                   "panda, flexarm, flexarm-stiff, rov, suite, sweep, tune, learn, plot, "
                                   "perf, table, convergence, compare, claims, figures, export-fmu, "
                                   "check-controller, check-estimator, check-thresholds")


def test_a_reference_leaving_the_limits_is_refused_naming_the_joint():
    limits = joint_limits("panda")
    home = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    near = home.copy()
    near[3] = -0.3  # joint 4 close to its upper limit, -0.0698 rad
    wide = SlowSinusoids(near, limits.lower - 5.0, limits.upper + 5.0)  # amplitudes not bounded by limits
    t = np.arange(0.0, 10.0, 1e-3)
    with pytest.raises(InvalidParameter) as info:
        check_joint_limits(2, t, wide.sample(t).p, limits.lower, limits.upper, limits.names)
    assert str(info.value).startswith("trajectory 2 leaves the limits of joint 'panda_joint4' "
                                      "[-3.072, -0.0698] rad: it reaches ")
    check_joint_limits(1, t, Regulation(home, limits.lower, limits.upper).sample(t).p, limits.lower,
                       limits.upper, limits.names)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_the_robot_is_drawn_to_its_tool(name):
    system = SYSTEMS.get(name)
    plant = system.make_plant()
    q = np.array(system.trajectory(1, plant).sample(np.zeros(1)).p)
    outline, tool = plant.draw(q)
    assert outline.shape == (1, len(system.k1) + 2, 3)
    reach = np.linalg.norm(tool[0] - outline[0, 0])
    assert 0.3 < reach < 1.2  # [m] a plausible arm's reach


def test_robot_recording_has_every_joint_and_the_3d_robot(tmp_path):
    import rerun as rr

    proc = run_bench("panda", "--traj", "3", "--duration", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    reader = rr.chunk.RrdReader(str(tmp_path / "runs" / "panda-traj3-d1s.rrd"))
    entities = {c.entity_path for c in reader.stream()}
    assert {f"/panda/state/x{i}" for i in range(1, 15)} <= entities
    assert {"/panda/input/u7", "/panda/scene/body", "/panda/scene/path", "/panda/lyapunov/V"} <= entities


def test_ur5_task_space_reference_puts_mujocos_tool_on_the_circle():
    """Pinocchio's IK solution, drawn by MuJoCo's forward kinematics: the tool is on the circle."""
    system = SYSTEMS.get("ur5")
    plant = system.make_plant()
    traj = system.trajectory(8, plant)
    t = np.linspace(0.0, 5.0, 60)
    _, tool = plant.draw(traj.sample(t).p)
    expected = np.array([traj.tool(tk)[0] for tk in t])
    np.testing.assert_allclose(tool, expected, atol=1e-9)
    assert np.ptp(tool[:, 2]) == pytest.approx(2 * traj.RADIUS, rel=1e-3)
