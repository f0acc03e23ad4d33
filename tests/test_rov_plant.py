"""The BlueROV2 Heavy plant against truths independent of its callback: Fossen's 6-DOF equations
written here in Euler angles with the closed-form restoring vector, an RK4 integration of them at
a fine step, the analytic terminal sinking speed and righting rate, and MuJoCo's conventions."""

from __future__ import annotations

import functools
import math

import mujoco
import numpy as np
import pytest

from flatloops.method.attitude import euler_from_quaternion, quaternion_from_euler
from flatloops.parameters.rov import (
    BLUEROV2_HEAVY_6DOF,
    THRUST_LIMIT,
    THRUSTER_AXES,
    THRUSTER_POSITIONS,
    allocation_matrix,
)
from flatloops.plants import native_hydrodynamics, native_rov
from flatloops.plants.rov import ROVPlant
from flatloops.plants.rov_hydrodynamics import ThrusterFailure, Waves

P = BLUEROV2_HEAVY_6DOF


def S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@functools.lru_cache
def _constant_matrices(params):
    """M_RB, M_A, (M_RB + M_A)^-1, D_l, the quadratic damping and B, once per parameter set."""
    MRB = np.zeros((6, 6))
    MRB[:3, :3], MRB[3:, 3:] = params.mass * np.eye(3), np.diag(params.inertia)
    MA = np.diag(params.added_mass)
    return (MRB, MA, np.linalg.inv(MRB + MA), np.diag(params.linear_damping),
            np.array(params.quadratic_damping), np.array(allocation_matrix()))


def fossen_acceleration(eta, nu, f, params=P, current=(0.0, 0.0, 0.0)):
    """Fossen (2011) Eq. 6.25 in matrix form with Euler angles: M nu_r' + C(nu_r) nu_r + D nu_r +
    g(eta) = tau, the rigid-body Coriolis on nu; g(eta) of Eq. 4.6; written apart from the callback."""
    phi, theta, psi = eta[3:]
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    R = np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                  [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                  [-st, ct * sf, ct * cf]])
    MRB, MA, M_inverse, D_linear, quadratic, B_thrust = _constant_matrices(params)
    m = params.mass
    Ig = MRB[3:, 3:]
    v, w = nu[:3], nu[3:]
    CRB = np.zeros((6, 6))
    CRB[:3, 3:] = CRB[3:, :3] = -m * S(v)
    CRB[3:, 3:] = -S(Ig @ w)
    vc = R.T @ np.asarray(current, float)
    nur = nu - np.concatenate([vc, np.zeros(3)])
    A11, A22 = MA[:3, :3], MA[3:, 3:]
    CA = np.zeros((6, 6))
    CA[:3, 3:] = CA[3:, :3] = -S(A11 @ nur[:3])
    CA[3:, 3:] = -S(A22 @ nur[3:])
    D = D_linear + np.diag(quadratic * np.abs(nur))
    W, B = params.weight, params.buoyancy
    xb, yb, zb = params.buoyancy_centre
    g = np.array([(W - B) * st, -(W - B) * ct * sf, -(W - B) * ct * cf,
                  yb * B * ct * cf - zb * B * ct * sf,
                  -zb * B * st - xb * B * ct * cf,
                  xb * B * ct * sf + yb * B * st])
    tau = B_thrust @ f
    # nu_r' = nu' - nu_c', nu_c' = (-w x R^T c, 0)
    nuc_dot = np.concatenate([-S(w) @ vc, np.zeros(3)])
    rhs = tau - CRB @ nu - CA @ nur - D @ nur - g + MA @ nuc_dot
    return M_inverse @ rhs, R


def mujoco_body_acceleration(plant):
    """nu' from MuJoCo's qacc: v' = R^T a_world - w x v, w' = qacc[3:6]."""
    x13, x46 = plant.measure()
    R = plant.data.xmat[1].reshape(3, 3)
    a = plant.data.qacc
    return np.concatenate([R.T @ a[:3] - np.cross(x46[3:], x46[:3]), a[3:6]])


def random_state(rng):
    eta = np.concatenate([rng.uniform(-3, 3, 3), rng.uniform(-1.2, 1.2, 2), rng.uniform(-3, 3, 1)])
    nu = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-1.5, 1.5, 3)])
    f = rng.uniform(-60, 60, 8)  # beyond the +-40 N limits: MuJoCo clips, so must the callback
    return eta, nu, f


@pytest.mark.parametrize("current", [(0.0, 0.0, 0.0), (0.3, -0.2, 0.1)])
def test_acceleration_equals_independent_fossen_at_random_states(current):
    rng = np.random.default_rng(7)
    with ROVPlant(current=current) as plant:
        worst = 0.0
        for _ in range(200):
            eta, nu, f = random_state(rng)
            plant.reset(eta, nu)
            plant.data.ctrl[:] = f
            mujoco.mj_forward(plant.model, plant.data)
            got = mujoco_body_acceleration(plant)
            want, _ = fossen_acceleration(eta, nu, np.clip(f, -THRUST_LIMIT, THRUST_LIMIT),
                                          current=np.array(current))
            worst = max(worst, float(np.max(np.abs(got - want)) / np.max(np.abs(want))))
        assert worst < 1e-12


def test_without_the_callback_the_acceleration_is_another():
    rng = np.random.default_rng(7)
    eta, nu, f = random_state(rng)
    with ROVPlant(hydrodynamics=False) as plant:
        plant.reset(eta, nu)
        plant.data.ctrl[:] = f
        mujoco.mj_forward(plant.model, plant.data)
        got = mujoco_body_acceleration(plant)
    want, _ = fossen_acceleration(eta, nu, np.clip(f, -THRUST_LIMIT, THRUST_LIMIT))
    assert np.max(np.abs(got - want)) > 1.0


def _euler_rate_map(phi, theta):
    return np.array([[1, np.sin(phi) * np.tan(theta), np.cos(phi) * np.tan(theta)],
                     [0, np.cos(phi), -np.sin(phi)],
                     [0, np.sin(phi) / np.cos(theta), np.cos(phi) / np.cos(theta)]])


def _thrusts(t):
    """A 10 s thrust programme that rolls to about 100 deg and pitches to about 80 deg."""
    return np.array([8 * np.sin(0.7 * t), -6 * np.cos(0.5 * t), 5.0, -4 * np.sin(t), 20 * np.sin(0.9 * t),
                     12.0 * np.cos(0.4 * t), -15 * np.sin(0.6 * t), 9.0])


def _independent_run(eta, nu, duration, h, control_period=1e-3):
    """RK4 of eta' = J nu, nu' = Fossen, at step h, thrust held per control period."""
    x = np.concatenate([eta, nu])

    def rhs(x, f):
        e, n = x[:6], x[6:]
        acc, R = fossen_acceleration(e, n, f)
        return np.concatenate([R @ n[:3], _euler_rate_map(e[3], e[4]) @ n[3:], acc])

    sub = round(control_period / h)
    out = [x.copy()]
    for k in range(round(duration / control_period)):
        f = _thrusts(k * control_period)
        for _ in range(sub):
            k1 = rhs(x, f)
            k2 = rhs(x + h / 2 * k1, f)
            k3 = rhs(x + h / 2 * k2, f)
            k4 = rhs(x + h * k3, f)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.array(out)


@pytest.fixture(scope="module")
def ten_second_runs():
    eta0, nu0 = np.array([0.0, 0.0, 5.0, 0.2, -0.1, 0.4]), np.array([0.3, -0.1, 0.05, 0.5, -0.3, 0.2])
    with ROVPlant() as plant:
        plant.reset(eta0, nu0)
        mujoco_states = [np.concatenate(plant.measure())]
        for k in range(10_000):
            plant.actuate(_thrusts(k * 1e-3))
            plant.step()
            mujoco_states.append(np.concatenate(plant.measure()))
    with ROVPlant(hydrodynamics=False) as bare:
        bare.reset(eta0, nu0)
        for k in range(10_000):
            bare.actuate(_thrusts(k * 1e-3))
            bare.step()
        bare_end = bare.measure()[0]
    fine = _independent_run(eta0, nu0, 10.0, 5e-4)  # its own error: about 2e-9
    return np.array(mujoco_states), fine, bare_end


def test_ten_second_run_equals_an_independent_fine_integration(ten_second_runs):
    mujoco_states, fine, _ = ten_second_runs
    # the run goes far from level: the comparison covers large attitudes
    assert np.max(np.abs(mujoco_states[:, 3])) > math.radians(60)
    assert np.max(np.abs(mujoco_states[:, 4])) > math.radians(30)
    diff = mujoco_states - fine
    diff[:, 3:6] = (diff[:, 3:6] + np.pi) % (2 * np.pi) - np.pi  # angles compare modulo 2 pi
    assert np.max(np.abs(diff)) < 1e-7


def test_without_the_callback_the_run_ends_metres_away(ten_second_runs):
    _, fine, bare_end = ten_second_runs
    assert np.linalg.norm(bare_end[:3] - fine[-1, :3]) > 1.0


def test_allocation_read_back_from_the_compiled_model_is_the_documented_one():
    """Apply each thruster alone with MuJoCo's own actuator stage (no callback, no gravity): the
    generalized force is column i of B computed from the documented positions and axes."""
    B = np.array(allocation_matrix())
    for i, ((x, y, z), d) in enumerate(zip(THRUSTER_POSITIONS, THRUSTER_AXES, strict=True)):
        np.testing.assert_allclose(B[:3, i], d)
        np.testing.assert_allclose(B[3:, i], np.cross([x, y, z], d))
    # the horizontal thrusters' 8.5 cm offset gives +-0.060 in the roll and pitch rows
    np.testing.assert_allclose(np.abs(B[3:5, :4]), 0.085 * math.sqrt(0.5), rtol=1e-12)
    with ROVPlant(hydrodynamics=False) as plant:
        plant.model.opt.gravity[:] = 0
        plant.reset(np.array([0, 0, 5.0, 0.3, -0.4, 1.1]), np.zeros(6))
        R = plant.data.xmat[1].reshape(3, 3)
        for i in range(8):
            plant.data.ctrl[:] = 0
            plant.data.ctrl[i] = 1.0
            mujoco.mj_forward(plant.model, plant.data)
            q = plant.data.qfrc_actuator
            np.testing.assert_allclose(np.concatenate([R.T @ q[:3], q[3:6]]), B[:, i], atol=1e-15)


def test_a_command_beyond_the_limits_acts_exactly_as_the_clipped_one():
    f = np.array([55.0, -70.0, 12.0, 41.0, -40.5, 3.0, 100.0, -1.0])
    ends = []
    for command in (f, np.clip(f, -THRUST_LIMIT, THRUST_LIMIT)):
        with ROVPlant() as plant:
            plant.reset(np.array([0, 0, 5.0, 0.1, 0.1, 0.2]), np.zeros(6))
            plant.actuate(command)
            plant.step(500)
            ends.append(np.concatenate(plant.measure()))
    np.testing.assert_array_equal(ends[0], ends[1])


def test_terminal_sinking_speed_is_the_analytic_one():
    """Level, no thrust: W - B = 0.98 N sinks the vehicle at Z_w w + Z_w|w| w^2 = W - B."""
    want = P.terminal_sink_speed()
    assert want == pytest.approx((-33.0 + math.sqrt(33.0**2 + 4 * 190.0 * (P.weight - P.buoyancy))) / 380.0)
    assert want == pytest.approx(0.0259, abs=5e-5)
    with ROVPlant() as plant:
        plant.reset(np.array([0, 0, 5.0, 0, 0, 0]), np.zeros(6))
        plant.step(20_000)
        x13, x46 = plant.measure()
    assert x46[2] == pytest.approx(want, rel=1e-6)
    np.testing.assert_allclose(x13[3:], 0, atol=1e-12)


def test_righting_from_a_20_degree_roll_at_the_rate_the_offset_predicts():
    """Linearised roll: (I_xx + K_p') phi'' + K_p|p| |p| p = -z_b B phi (no linear roll damping):
    the initial angular acceleration is -z_b B sin(phi) / (I_xx + K_p'), the restoring stiffness
    of a 1 cm offset; it swings back through level."""
    phi0 = math.radians(20)
    with ROVPlant() as plant:
        plant.reset(np.array([0, 0, 5.0, phi0, 0, 0]), np.zeros(6))
        inertia = P.inertia[0] + P.added_mass[3]
        want = -0.01 * P.buoyancy * math.sin(phi0) / inertia
        assert plant.data.qacc[3] == pytest.approx(want, rel=1e-9)
        period = 2 * math.pi / math.sqrt(0.01 * P.buoyancy / inertia)
        rolls = []
        for _ in range(round(period / 2 / 1e-3)):
            plant.step()
            rolls.append(plant.measure()[0][3])
    rolls = np.array(rolls)
    assert rolls.min() < 0.0 < phi0  # swung back through level within half a small-angle period
    assert abs(rolls[-1]) < phi0


def test_free_joint_conventions():
    """qvel[0:3] is the world-frame velocity of the origin, qvel[3:6] the body-frame angular
    velocity: a body spun about its own x axis, pitched 90 deg about y, moves its world z."""
    with ROVPlant(hydrodynamics=False) as plant:
        plant.model.opt.gravity[:] = 0
        mujoco.mj_resetData(plant.model, plant.data)
        plant.data.qpos[3:7] = quaternion_from_euler(0.0, 0.0, math.pi / 2)  # yawed 90 deg
        plant.data.qvel[0:3] = (1.0, 0.0, 0.0)  # world north
        plant.data.qvel[3:6] = (0.0, 0.0, 0.0)
        mujoco.mj_forward(plant.model, plant.data)
        x13, x46 = plant.measure()
        np.testing.assert_allclose(x46[:3], (0.0, -1.0, 0.0), atol=1e-15)  # north = body -y when facing east
        plant.data.qvel[:] = 0
        plant.data.qvel[3] = 0.5  # about the body x axis, which points east
        plant.step(1000)
        phi, theta, psi = euler_from_quaternion(*plant.data.qpos[3:7])
        assert phi == pytest.approx(0.5, abs=1e-9) and psi == pytest.approx(math.pi / 2, abs=1e-9)


@pytest.fixture(scope="module")
def c_available():
    if native_rov.library() is None:
        pytest.skip("the C callback cannot be built here (announced on stderr)")


@pytest.mark.parametrize("options", [
    {}, {"current": (0.2, -0.1, 0.05), "waves": Waves((5, 3, 2, 0.3, 0.2, 0.4), (7, 9, 11, 5, 6, 13),
                                                      (0, 1, 2, 0, 0.5, 1))},
    {"failure": ThrusterFailure(2, 0.4), "ctrl_limits": 20.0},
])
def test_c_and_python_callbacks_are_bitwise_equal(c_available, options):
    ends = []
    for reference in (False, True):
        ctx = native_hydrodynamics.python_reference() if reference else _null()
        with ctx, ROVPlant(**options) as plant:
            assert plant.native is not reference
            plant.reset(np.array([0.0, 0.0, 5.0, 0.2, -0.1, 0.4]),
                        np.array([0.3, -0.1, 0.05, 0.5, -0.3, 0.2]))
            states = []
            for k in range(1000):
                plant.actuate(_thrusts(k * 1e-3))
                plant.step()
                states.append(np.concatenate([plant.data.qpos, plant.data.qvel]))
            ends.append(np.array(states))
    np.testing.assert_array_equal(ends[0], ends[1])


def _null():
    from contextlib import nullcontext

    return nullcontext()


def test_a_failed_thruster_delivers_nothing_from_its_time():
    """Only thruster 5 pushes (up, at the front-right): before the failure the vehicle pitches
    and rolls, after it moves as with no thrust at all."""
    def run(failure, command):
        with ROVPlant(failure=failure) as plant:
            plant.reset(np.array([0, 0, 5.0, 0, 0, 0]), np.zeros(6))
            plant.actuate(command)
            plant.step(300)
            return np.concatenate(plant.measure())

    push = np.zeros(8)
    push[4] = 30.0
    failed_at_start = run(ThrusterFailure(5, 0.0), push)
    np.testing.assert_allclose(failed_at_start, run(None, np.zeros(8)), rtol=0, atol=1e-15)
    assert not np.array_equal(run(ThrusterFailure(5, 0.2), push), failed_at_start)
    assert not np.array_equal(run(ThrusterFailure(5, 0.2), push), run(None, push))


def test_without_a_compiler_the_rov_uses_python_says_so_once_and_moves_the_same(tmp_path):
    import json
    import os
    import subprocess
    import sys

    code = ("import numpy as np\n"
            "from flatloops.plants.rov import ROVPlant\n"
            "p = ROVPlant(); q = ROVPlant()\n"
            "assert not p.native and not q.native\n"
            "p.reset(np.array([0, 0, 5.0, 0.2, -0.1, 0.4]), np.array([0.3, -0.1, 0.05, 0.5, -0.3, 0.2]))\n"
            "p.actuate(np.array([8.0, -6, 5, -4, 20, 12, -15, 9])); p.step(200)\n"
            "import json; print(json.dumps(np.concatenate([p.data.qpos, p.data.qvel]).tolist()))\n")
    env = {**os.environ, "CC": "/nonexistent/cc", "FLATLOOPS_CACHE": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "C kernel 'rov_hydrodynamics' unavailable" in lines[0], lines
    python = np.array(json.loads(done.stdout))  # the Python reference's state
    with ROVPlant() as plant:
        plant.reset(np.array([0, 0, 5.0, 0.2, -0.1, 0.4]), np.array([0.3, -0.1, 0.05, 0.5, -0.3, 0.2]))
        plant.actuate(np.array([8.0, -6, 5, -4, 20, 12, -15, 9]))
        plant.step(200)
        np.testing.assert_array_equal(np.concatenate([plant.data.qpos, plant.data.qvel]), python)
