"""The elastic-joint arm: MuJoCo is exactly Spong's model, Pinocchio's link model is MuJoCo's
links, every derivative the four-stage law uses is exact, and the closed loop decays as the
linear error system of the gains predicts."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from conftest import run_bench
from flatloops.controllers import SuccessiveLoops
from flatloops.errors import InvalidParameter
from flatloops.method.loops import successive_loops
from flatloops.models.flex_arm import FlexArmModel
from flatloops.parameters.mjcf import asset_path
from flatloops.plants.flex_arm import ROTOR_INERTIA, SOFT, STIFF, FlexArmPlant
from flatloops.runner.case import prepare_case, run_case
from flatloops.runner.sim import simulate
from flatloops.systems import SYSTEMS
from flatloops.trajectories.flex_arm import FLEX_ARM_TRAJECTORIES

J = np.array(ROTOR_INERTIA)


def random_state(rng):
    q = rng.uniform(-np.pi, np.pi, 3)
    return q, q + rng.uniform(-0.3, 0.3, 3), rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)


@pytest.mark.parametrize("stiffness", [SOFT, STIFF, (80.0, 120.0, 150.0)])
def test_mujoco_integrates_spongs_model(stiffness):
    """MuJoCo's accelerations at random states equal M^-1 (K (theta - q) - C q' - G) and
    J^-1 (u - K (theta - q)), with M, C, G from Pinocchio of the links alone."""
    k = np.broadcast_to(np.asarray(stiffness, float), (3,))
    plant = FlexArmPlant(stiffness)
    model = FlexArmModel(asset_path("flex_arm.xml"), k, J)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, theta, dq, dtheta = random_state(rng)
        u = rng.uniform(-10, 10, 3)
        plant.reset(np.concatenate([q, theta]), np.concatenate([dq, dtheta]))
        plant.data.ctrl[:] = u
        mujoco.mj_forward(plant.model, plant.data)
        acc = plant.data.qacc[plant.dof_index]
        ddq = pin.aba(model.pin_model, model.pin_data, q, dq, k * (theta - q))
        ddtheta = (u - k * (theta - q)) / J
        np.testing.assert_allclose(acc[:3], ddq, rtol=1e-9, atol=1e-9 * np.abs(ddq).max())
        np.testing.assert_allclose(acc[3:], ddtheta, rtol=1e-9, atol=1e-9 * np.abs(ddtheta).max())


def test_a_stiffness_change_shows_in_the_plant():
    soft, stiff = FlexArmPlant(SOFT), FlexArmPlant(STIFF)
    for plant in (soft, stiff):
        plant.reset(np.array([0.1, 0.2, 0.3, 0.2, 0.2, 0.3]), np.zeros(6))
        mujoco.mj_forward(plant.model, plant.data)
    assert np.abs(stiff.data.qacc[3] - 10 * soft.data.qacc[3]) < 1e-9 * abs(stiff.data.qacc[3])


def test_pinocchio_link_model_is_mujocos_links():
    """M and the bias forces of the link joints, rotors held still, agree to 1e-9."""
    plant = FlexArmPlant(SOFT)
    model = FlexArmModel(asset_path("flex_arm.xml"), SOFT, J)
    rng = np.random.default_rng(1)
    full = np.zeros((plant.model.nv, plant.model.nv))
    for _ in range(20):
        q, _, dq, _ = random_state(rng)
        plant.reset(np.concatenate([q, q]), np.concatenate([dq, np.zeros(3)]))  # springs relaxed
        mujoco.mj_forward(plant.model, plant.data)
        mujoco.mj_fullM(plant.model, plant.data, full)
        links = plant.dof_index[:3]
        np.testing.assert_allclose(full[np.ix_(links, links)], pin.crba(model.pin_model, model.pin_data, q),
                                   atol=1e-9)
        np.testing.assert_allclose(plant.data.qfrc_bias[links],
                                   pin.nonLinearEffects(model.pin_model, model.pin_data, q, dq), atol=1e-9)
        assert np.allclose(full[np.ix_(links, plant.dof_index[3:])], 0.0)  # no rotor-link coupling


def test_a_file_whose_first_body_is_not_the_links_is_refused(tmp_path):
    text = asset_path("flex_arm.xml").read_text()
    start, end = text.index('    <body name="rotor1"'), text.index("  </worldbody>")
    rotors = text[start:end]
    moved = text.replace(rotors, "").replace("  <worldbody>\n", "  <worldbody>\n" + rotors, 1)
    path = tmp_path / "rotors_first.xml"
    path.write_text(moved)
    with pytest.raises(InvalidParameter, match="the links must be the file's first top-level body"):
        FlexArmModel(path, SOFT, J)


@pytest.mark.parametrize("number", FLEX_ARM_TRAJECTORIES.keys())
def test_references_have_four_analytic_derivatives(number):
    traj = FLEX_ARM_TRAJECTORIES.get(number)()
    t = np.linspace(0.1, 9.9, 4001)
    h = 1e-5
    here, ahead, behind = traj.sample(t), traj.sample(t + h), traj.sample(t - h)
    for order in range(4):
        fd = (ahead[order] - behind[order]) / (2 * h)
        scale = max(1.0, np.abs(here[order + 1]).max())
        assert np.abs(fd - here[order + 1]).max() < 1e-6 * scale, (number, order)


def test_the_link_jerk_is_the_derivative_of_the_model_acceleration():
    model = FlexArmModel(asset_path("flex_arm.xml"), SOFT, J)
    rng = np.random.default_rng(2)
    q, theta, dq, dtheta = random_state(rng)
    states = model.stage_states(np.concatenate([q, theta]), np.concatenate([dq, dtheta]))
    ddq, dddq = states[0][2], states[0][3]

    def accel(s):  # along the motion: q, q' and theta advanced to first order in s
        return model.link_acceleration(q + dq * s + ddq * s * s / 2, dq + ddq * s, theta + dtheta * s)

    h = 1e-6
    np.testing.assert_allclose(ddq, accel(0.0), atol=1e-12)
    np.testing.assert_allclose(dddq, (accel(h) - accel(-h)) / (2 * h), rtol=1e-6, atol=1e-6)


def _regulation(rate: float, duration: float = 1.0):
    system = SYSTEMS.get("flexarm")
    case = prepare_case(system, 1, duration, rate)
    with case.plant as plant:
        law = SuccessiveLoops(case.setup(system.default_gains()))
        run = simulate(plant, law, case.trajectory, duration, rate, reference=case.reference)
    return case, law, run


@pytest.fixture(scope="module")
def regulation():
    return _regulation(1000.0)


def _linear_prediction(case, law, run) -> np.ndarray:
    """q - q_d of the linear error system z_i' = -K_i z_i + g_i z_(i+1), g_2 = M(q_d)^-1 K,
    integrated by RK4 from the errors the law sees at t = 0, at the run's instants."""
    x13, x46 = case.trajectory.initial_state()
    z = np.concatenate(successive_loops(law.model, law.gains.stages, x13, x46,
                                        tuple(f[0] for f in case.reference)).errors)
    k = [np.diag(g) for g in law.gains.stages]
    m = pin.crba(law.model.pin_model, law.model.pin_data, case.reference.p[0])
    g2 = np.linalg.solve(np.triu(m) + np.triu(m, 1).T, np.diag(law.model.stiffness))
    eye, zero = np.eye(3), np.zeros((3, 3))
    a = np.block([[-k[0], eye, zero, zero], [zero, -k[1], g2, zero], [zero, zero, -k[2], eye],
                  [zero, zero, zero, -k[3]]])
    dt = 1e-5
    sub, out = round(run.period / dt), []
    for _ in run.t:
        out.append(z[:3].copy())
        for _ in range(sub):
            k1 = a @ z
            k2 = a @ (z + dt / 2 * k1)
            k3 = a @ (z + dt / 2 * k2)
            k4 = a @ (z + dt * k3)
            z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(out)


def test_regulation_follows_the_linear_error_system_of_the_gains(regulation):
    """With the exact model the errors obey z_i' = -K_i z_i + g_i z_(i+1) (g_2 = M^-1 K, nearly
    constant while the arm holds a pose): the run's q - q_d follows that linear system, to the
    zero-order hold's error, which shrinks with the control period (measured: 9.6 % of the
    initial error at 1 kHz, 4.6 % at 4 kHz)."""
    deviation = {}
    for rate, (case, law, run) in ((1000.0, regulation), (4000.0, _regulation(4000.0))):
        deviation[rate] = np.abs(run.e13 - _linear_prediction(case, law, run)).max() / np.abs(run.e13).max()
    assert deviation[1000.0] < 0.12
    assert deviation[4000.0] < 0.6 * deviation[1000.0]


def test_virtual_control_derivative_matches_a_finite_difference(regulation):
    _, _, run = regulation
    fd = (run.x46_star[2:] - run.x46_star[:-2]) / (2 * run.period)
    scale = np.abs(run.x46_star_dot).max()
    assert np.abs(fd - run.x46_star_dot[1:-1]).max() < 2e-3 * scale


@pytest.mark.parametrize("system, bound", [("flexarm", 1e-3), ("flexarm-stiff", 1e-3)])
def test_fast_sinusoids_are_tracked(system, bound):
    m = run_case(system, 3, duration=4.0).metrics
    assert m.status == "ok" and m.rms_e13 < bound


def test_the_command_line_runs_the_flex_arm_and_lists_it(tmp_path):
    proc = run_bench("flexarm", "--traj", "1", "--duration", "1", "--k4", "150", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "K3 = 60,60,60, K4 = 150,150,150" in proc.stdout
    assert (tmp_path / "runs" / "flexarm-traj1-d1s-k4_150.rrd").is_file()
    listed = run_bench("--list", cwd=tmp_path).stdout
    assert "flexarm-stiff" in listed
    refused = run_bench("flexarm", "--traj", "3", "--controller", "pd", cwd=tmp_path)  # two stages only
    assert refused.returncode == 2
    assert refused.stderr.strip() == ("bench: error: controller 'pd' supports arm, auv, ur5, panda, rov, not "
                                      "'flexarm'")


class DroppedDynamicsRate(FlexArmModel):
    """A wrong derivative of the virtual control alpha_2: its time derivatives without those of
    the link dynamics (alpha_2' = q', alpha_2'' = q'', the RNEA jets' rate terms dropped)."""

    def stage_inverse(self, stage, x13, x46, rate, states):
        out = super().stage_inverse(stage, x13, x46, rate, states)
        return [out[0], states[1][0], states[1][1]] if stage == 2 else out


class SignError(SuccessiveLoops):
    """The reference velocity fed forward with the wrong sign."""

    def step(self, t, x13, x46, ref):
        return super().step(t, x13, x46, ref._replace(v=-ref.v))


@pytest.mark.parametrize("mutant", ["dropped derivative term", "stiffness +10 %", "sign error"])
def test_ci_thresholds_catch_a_broken_four_stage_law(mutant):
    from bench.thresholds import violations
    from flatloops.runner.metrics import compute_metrics

    system = SYSTEMS.get("flexarm")
    case = prepare_case(system, 3, 10.0)
    setup = case.setup(system.default_gains())
    if mutant == "dropped derivative term":  # measured: rms 1.73e-3 against the limit 1.29e-3
        setup = replace(setup, model=DroppedDynamicsRate(asset_path("flex_arm.xml"), SOFT, J))
    elif mutant == "stiffness +10 %":
        setup = replace(setup, model=FlexArmModel(asset_path("flex_arm.xml"), 1.1 * SOFT, J))
    law = (SignError if mutant == "sign error" else SuccessiveLoops)(setup)
    with case.plant as plant:
        run = simulate(plant, law, case.trajectory, 10.0, 1000.0, reference=case.reference)
    assert violations(compute_metrics(run, system.steady_after), "flexarm", 3, duration=10.0) != []
