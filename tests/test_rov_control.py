"""Successive loops on the six-degree-of-freedom ROV: the Euler-angle stage 1 against finite
differences, decay rates the gains predict, V, the CI thresholds, the allocations against their
optimality conditions, the attitude refusal and what the interface tells a controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.thresholds import violations
from flatloops.controllers import Setup, SuccessiveLoops
from flatloops.errors import InvalidParameter
from flatloops.method import Gains
from flatloops.method.allocation import MOMENT_WEIGHT, REGULARISATION, make_allocation
from flatloops.method.attitude import EulerKinematics, check_attitude, rotation
from flatloops.models.rov import ROVModel
from flatloops.parameters.rov import THRUST_LIMIT, allocation_matrix
from flatloops.plants.rov import ROVPlant
from flatloops.runner.case import prepare_case, run_case
from flatloops.runner.sim import simulate
from flatloops.systems import SYSTEMS

ROV = SYSTEMS.get("rov")
B = np.array(allocation_matrix())


def test_pull_back_derivative_equals_a_central_difference_along_the_flow():
    """nu* = J^-1(eta) w; its derivative along eta' = J nu, w' given, by central differences."""
    rng = np.random.default_rng(3)
    kin = EulerKinematics()
    for _ in range(20):
        eta = np.concatenate([rng.uniform(-2, 2, 3), rng.uniform(-1.0, 1.0, 2), rng.uniform(-2.5, 2.5, 1)])
        nu, w, w_dot = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
        star, star_dot = kin.pull_back(eta, nu, w, w_dot)
        np.testing.assert_allclose(kin.matrix(eta) @ star, w, atol=1e-14)
        h = 1e-6
        eta_dot = kin.rate(eta, nu)
        ahead = kin.pull_back(eta + h * eta_dot, nu, w + h * w_dot, w_dot)[0]
        behind = kin.pull_back(eta - h * eta_dot, nu, w - h * w_dot, w_dot)[0]
        np.testing.assert_allclose(star_dot, (ahead - behind) / (2 * h), atol=1e-8)


def test_the_transpose_is_j_transpose():
    eta = np.array([0.1, 0.2, 5.0, 0.4, -0.3, 1.2])
    z = np.arange(1.0, 7.0)
    np.testing.assert_allclose(EulerKinematics().transpose(eta, z), EulerKinematics().matrix(eta).T @ z)


def test_model_acceleration_of_its_thrusts_is_mujocos():
    """The controller's model (NumPy, its own code) against the plant at a state: the thrusts the
    model allocates for an acceleration make MuJoCo accelerate so (unsaturated)."""
    import mujoco

    model = ROVModel()
    eta, nu = np.array([0.3, -0.2, 5.0, 0.3, -0.2, 0.7]), np.array([0.2, -0.1, 0.05, 0.2, 0.1, -0.3])
    wanted = np.array([0.05, -0.02, 0.01, 0.1, -0.05, 0.08])
    u = model.input_for(eta, nu, wanted)
    assert np.abs(u).max() < THRUST_LIMIT
    with ROVPlant() as plant:
        plant.reset(eta, nu)
        plant.data.ctrl[:] = u
        mujoco.mj_forward(plant.model, plant.data)
        R = plant.data.xmat[1].reshape(3, 3)
        a = plant.data.qacc
        got = np.concatenate([R.T @ a[:3] - np.cross(nu[3:], nu[:3]), a[3:6]])
    np.testing.assert_allclose(got, wanted, atol=1e-12)


K1 = np.array([0.5, 0.6, 0.7, 1.0, 1.2, 1.4])
K2 = np.array([8.0] * 6)


def _station_keeping(model=None):
    controller = SuccessiveLoops(Setup.for_model(model or ROVModel(), Gains.of(K1, K2, 6)))
    with ROVPlant() as plant:
        return simulate(plant, controller, ROV.trajectory(1, plant), duration=12.0, rate=1000.0)


def _decay_rates(run, window=(2.0, 12.0), floor=1e-7):
    rates = []
    for i in range(6):
        e = np.abs(run.e13[:, i])
        use = (run.t >= window[0]) & (run.t <= window[1]) & (e > floor)
        rates.append(-np.polyfit(run.t[use], np.log(e[use]), 1)[0])
    return np.array(rates)


def test_e13_decays_at_rate_k1_on_every_axis():
    """With the exact model e46 dies at K2 and then e13 at K1, axis by axis (J couples them only
    through e46)."""
    np.testing.assert_allclose(_decay_rates(_station_keeping()), K1, rtol=0.10)


class NoRestoring(ROVModel):
    """Forgets the hydrostatic restoring force (a model error the decay check must catch)."""

    def drift(self, x13, x46):
        p = self.params
        R = rotation(float(x13[3]), float(x13[4]), float(x13[5]))
        down = R[2]
        restoring = np.concatenate([(p.weight - p.buoyancy) * down,
                                    np.cross(p.buoyancy_centre, -p.buoyancy * down)])
        return super().drift(x13, x46) - restoring / self.inertia


def test_decay_check_catches_a_model_without_restoring_forces():
    rates = _decay_rates(_station_keeping(NoRestoring()))
    assert np.any(np.abs(rates - K1) > 0.10 * K1)


@pytest.fixture(scope="module")
def nominal_runs():
    """Flatness on the eight trajectories at the defaults, stepped as one vectorised batch (each
    copy bitwise its single run: test_batch.py)."""
    from flatloops.runner.batch import simulate_batch
    from flatloops.runner.case import start_case

    started = [start_case("rov", number) for number in ROV.trajectories.keys()]
    cases = [s.case for s in started]
    try:
        runs = simulate_batch([c.plant for c in cases], [s.law for s in started],
                              [c.reference for c in cases], cases[0].t, cases[0].rate,
                              [c.trajectory.initial_state() for c in cases],
                              [c.noise for c in cases], cases[0].delay, [s.label for s in started],
                              [c.input_bias for c in cases], keep_states=True)
    finally:
        for c in cases:
            c.plant.close()
    return {s.case.trajectory.number: s.finish(run) for s, run in zip(started, runs, strict=True)}


@pytest.mark.parametrize("number", range(1, 9))
def test_nominal_runs_meet_the_ci_thresholds_and_v_settles(nominal_runs, number):
    result = nominal_runs[number]
    assert result.metrics.status == "ok"
    assert violations(result.metrics, "rov", number) == []
    if number != 7:  # the fast helix saturates: V need not decrease there
        assert result.metrics.V_floor < 1e-4 * result.run.lyapunov[0]


def test_every_input_stays_within_the_limits(nominal_runs):
    for result in nominal_runs.values():
        assert np.abs(result.run.u).max() <= THRUST_LIMIT


def test_the_fast_helix_saturates_and_the_qp_allocation_keeps_the_attitude(nominal_runs):
    """Under saturation pinv-and-clip loses the roll and pitch rows (the clipped horizontal
    thrusters' moments are not made up); the bounded least squares redistributes."""
    pinv = nominal_runs[7]
    qp = run_case("rov", 7, params={"allocation": "qp"})
    assert pinv.metrics.saturated > 0.5 and qp.metrics.saturated > 0.5
    steady = pinv.run.t >= ROV.steady_after

    def attitude_rms(run):
        return math.degrees(float(np.sqrt(np.mean(np.sum(run.e13[steady, 3:] ** 2, axis=1)))))

    assert attitude_rms(qp.run) < attitude_rms(pinv.run) / 5


def _kkt_violation(alloc, tau, u):
    """How far u is from optimal for min |B u - tau|_W^2 + eps |u|^2, |u| <= limit: the gradient
    vanishes on free entries and pushes outwards on entries at a bound."""
    weight = np.array([1, 1, 1, MOMENT_WEIGHT, MOMENT_WEIGHT, MOMENT_WEIGHT])
    grad = 2 * (B.T @ (weight * (B @ u - tau)) + REGULARISATION * u)
    lim = alloc.limits
    at_upper, at_lower = u >= lim - 1e-9, u <= -lim + 1e-9
    free = ~(at_upper | at_lower)
    return max(np.abs(grad[free]).max(initial=0.0), grad[at_upper].max(initial=0.0),
               (-grad[at_lower]).max(initial=0.0))


def _residual(u, tau):
    weight = np.array([1, 1, 1, MOMENT_WEIGHT, MOMENT_WEIGHT, MOMENT_WEIGHT])
    return float(np.sum(weight * (B @ u - tau) ** 2))


def test_allocations_against_their_definitions():
    rng = np.random.default_rng(5)
    pinv, qp = make_allocation("pinv", B, THRUST_LIMIT), make_allocation("qp", B, THRUST_LIMIT)
    for _ in range(100):
        tau = rng.uniform(-20, 20, 6) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
        u = pinv(tau)
        if np.abs(u).max() < THRUST_LIMIT:  # unsaturated: exact, the least-norm solution, and qp agrees
            np.testing.assert_allclose(B @ u, tau, atol=1e-12)
            np.testing.assert_allclose(u, np.linalg.lstsq(B, tau, rcond=None)[0], atol=1e-12)
            np.testing.assert_allclose(qp(tau), u, atol=1e-5 * max(1.0, np.abs(u).max()))
    for _ in range(100):  # saturated: qp within the limits, optimal, and no worse than the clip
        tau = rng.uniform(-200, 200, 6) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
        u = qp(tau)
        assert np.abs(u).max() <= THRUST_LIMIT + 1e-9
        assert _kkt_violation(qp, tau, u) < 1e-6 * np.abs(tau).max()
        assert _residual(u, tau) <= _residual(pinv(tau), tau) + 1e-9


def test_an_unknown_allocation_and_one_on_a_system_without_thrusters_are_refused():
    with pytest.raises(InvalidParameter,
                       match="allocation = 'ls' is not allowed: it must be one of pinv, qp"):
        run_case("rov", 1, duration=0.01, params={"allocation": "ls"})
    with pytest.raises(InvalidParameter, match="allocation = 'qp' is not allowed: it must be pinv on arm"):
        run_case("arm", 1, duration=0.01, params={"allocation": "qp"})


def test_a_reference_near_pitch_90_degrees_is_refused(monkeypatch):
    from flatloops.trajectories.rov import RollPitch

    t = np.linspace(0, 1, 11)
    p = np.zeros((11, 6))
    p[5, 4] = math.radians(80.0)
    with pytest.raises(InvalidParameter,
                       match=r"trajectory 9 reaches pitch 80.0 deg at t = 0.500 s; .* <= 75.0 deg"):
        check_attitude(9, t, p)
    monkeypatch.setattr(RollPitch, "PITCH", math.radians(85.0))
    with pytest.raises(InvalidParameter, match="trajectory 5 reaches pitch"):
        prepare_case(ROV, 5)
    p[5, 4], p[7, 5] = 0.0, 3.0
    with pytest.raises(InvalidParameter, match="heading 171.9 deg"):
        check_attitude(9, t, p)


def test_every_reference_stays_in_the_euler_range():
    t = np.arange(0, ROV.duration + 1e-9, 1e-2)
    for number in ROV.trajectories.keys():
        check_attitude(number, t, ROV.trajectory(number, None).sample(t).p)


def test_the_setup_tells_the_thrust_matrix_and_limits_read_back_from_the_plant():
    case = prepare_case(ROV, 2, duration=0.1, scenarios=("saturation",))
    with case.plant as plant:
        setup = case.setup(ROV.default_gains())
        positions, axes = plant.thruster_geometry()
    np.testing.assert_allclose(setup.system.input_matrix,
                               np.vstack([axes.T, np.cross(positions, axes).T]), atol=1e-15)
    np.testing.assert_array_equal(setup.system.u_limits, np.full(8, THRUST_LIMIT / 2))
    np.testing.assert_array_equal(setup.model.limits, setup.system.u_limits)  # the allocation keeps them
    assert setup.system.input_matrix.shape == (6, 8) and len(setup.system.u_labels) == 8


def test_a_failed_thruster_costs_tracking_the_controller_is_not_told(nominal_runs):
    failed = run_case("rov", 2, scenarios=("failure",))
    assert failed.metrics.status == "ok"
    assert failed.metrics.rms_e13 > 100 * nominal_runs[2].metrics.rms_e13
    before = failed.run.t < 5.0  # the failure acts from t = 5 s (RK4's last stage of the step before)
    np.testing.assert_array_equal(failed.run.u[before], nominal_runs[2].run.u[before])


def test_the_documented_table_is_what_bench_table_prints(nominal_runs):
    from bench.table import markdown_table
    from conftest import REPO

    text = (REPO / "docs" / "systems" / "rov.md").read_text()
    block = text.split("<!-- table:rov -->\n")[1].split("<!-- /table:rov -->")[0]
    assert block.strip() == markdown_table("rov", {n: r.metrics for n, r in nominal_runs.items()})


def test_batched_runs_with_a_failed_thruster_are_bitwise_the_single_runs():
    """The failure acts inside the C callback from its time, copy by copy in mujoco.batch's
    threads (every other scenario: test_batch.py): the batched rows are the single runs'."""
    from flatloops.runner.evaluation import run_rows

    cases = [{"system": "rov", "controller": "flatness", "scenario": s, "trajectory": t, "seed": 0}
             for s, t in (("failure", 2), ("failure", 6), ("nominal", 2))]
    rows = run_rows(cases, 6.0)
    for case, row in zip(cases, rows, strict=True):
        single = run_case("rov", case["trajectory"], duration=6.0, scenarios=(case["scenario"],))
        assert row["status"] == "ok"
        assert row["metrics"]["rms_e13"] == single.metrics.rms_e13, case
        assert row["metrics"]["max_e13"] == single.metrics.max_e13, case


def test_ci_thresholds_catch_a_model_without_restoring_forces():
    from flatloops.runner.metrics import compute_metrics

    controller = SuccessiveLoops(Setup.for_model(NoRestoring(), ROV.default_gains()))
    with ROVPlant() as plant:
        run = simulate(plant, controller, ROV.trajectory(2, plant), ROV.duration, 1000.0)
    assert violations(compute_metrics(run, ROV.steady_after), "rov", 2) != []
