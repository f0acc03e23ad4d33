"""The MPC baselines: the solvers' models against Pinocchio and flatloops' AUV model, the weights
against the Riccati equation, the tracking the issue asks of them, the limits under saturation,
and every bad parameter refused in one line."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import run_bench
from flatloops.controllers import Setup, resolve
from flatloops.controllers.mpc import matched_weights, reference_grid, state_weights
from flatloops.errors import InvalidParameter
from flatloops.models import AUVModel
from flatloops.runner.case import run_case, start_case
from flatloops.trajectories.preview import Preview

crocoddyl = pytest.importorskip("crocoddyl")
casadi = pytest.importorskip("casadi")


def _planner(system: str):
    return resolve("mpc").build(Setup.of(system)).planner


@pytest.mark.parametrize("system", ["ur5", "panda", "arm"])
def test_crocoddyl_dynamics_are_pinocchio_s_aba_with_gravity(system):
    planner = _planner(system)
    model = planner._pin_model
    data = model.createData()
    assert np.linalg.norm(model.gravity.linear) == pytest.approx(9.81)  # (the planar arm's is along its axes)
    rng = np.random.default_rng(7)
    n = model.nv
    for _ in range(20):
        x, u = rng.uniform(-2, 2, 2 * n), rng.uniform(-20, 20, n)
        want = pin.aba(model, data, x[:n], x[n:], u)
        got = planner.dynamics(x, u)
        np.testing.assert_allclose(got[n:], want, rtol=1e-11, atol=1e-9)
        np.testing.assert_array_equal(got[:n], x[n:])


def test_a_crocoddyl_that_drops_gravity_is_refused_in_one_line():
    """The guard against the crocoddyl 3.2.1 / pin 4.1 combination: a planner whose dynamics differ
    from ABA with gravity (here: built on a model without gravity, checked against one with)."""
    from flatloops.controllers import mpc_crocoddyl

    with_gravity = _planner("ur5")._pin_model
    without = pin.Model(with_gravity)
    without.gravity.linear[:] = 0.0
    weight_x, terminal = state_weights(np.full(6, 5.0), np.full(6, 20.0))
    planner = mpc_crocoddyl.CrocoddylPlanner(without, 5, 0.01, weight_x, terminal, np.full(6, np.inf), 1)
    dropped = r"differ from Pinocchio's .*gravity dropped.*flatloops\[mpc\]"
    with pytest.raises(InvalidParameter, match=dropped):
        mpc_crocoddyl.check_gravity(planner, with_gravity)
    mpc_crocoddyl.check_gravity(_planner("ur5"), with_gravity)  # the right one passes


def test_the_nmpc_model_is_flatloops_auv_model():
    planner = _planner("auv")
    model = AUVModel()
    rng = np.random.default_rng(3)
    for _ in range(50):
        x13, x46, u = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3), rng.uniform(-80, 80, 3)
        want = np.concatenate([model.stage1.rate(x13, x46), model.last_rate(x13, x46, u)])
        got = planner.dynamics(np.concatenate([x13, x46]), u)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("k1, k2", [(5.0, 20.0), (1.0, 4.0), (3.0, 3.0)])
def test_matched_weights_give_the_flatness_poles_and_solve_the_riccati_equation(k1, k2):
    (q,), (p,) = matched_weights(np.array([k1]), np.array([k2]))
    a, b = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    residual = a.T @ p + p @ a - p @ b @ b.T @ p + np.diag(q)  # the continuous ARE, R = 1
    np.testing.assert_allclose(residual, 0.0, atol=1e-9 * (k1 * k2) ** 2)
    assert np.all(np.linalg.eigvalsh(p) > 0)
    gain = b.T @ p  # the LQR law w = -B^T P e
    np.testing.assert_allclose(gain, [[k1 * k2, k1 + k2]], rtol=1e-12)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(a - b @ gain).real), sorted([-k1, -k2]), rtol=1e-9)
    weight_x, big = state_weights(np.array([k1, k1]), np.array([k2, k2]))
    np.testing.assert_array_equal(weight_x, [q[0], q[0], q[1], q[1]])
    np.testing.assert_array_equal(big[np.ix_([0, 2], [0, 2])], p)


def test_the_reference_past_the_run_s_end_is_its_taylor_expansion():
    t = np.linspace(0.0, 1.0, 11)
    preview = Preview(lambda times: _sine(times), t, _sine(t), 1.0)
    grid = reference_grid(preview, 0.05, 10)
    times = np.arange(len(grid.p)) * 0.05
    inside = times <= 1.0
    np.testing.assert_allclose(grid.p[inside], _sine(times[inside]).p, rtol=0, atol=1e-15)
    end, tau = _sine(np.array([1.0])), times[~inside] - 1.0
    p, v, a = end.p[0, 0], end.v[0, 0], end.a[0, 0]
    np.testing.assert_allclose(grid.p[~inside, 0], p + v * tau + 0.5 * a * tau**2)
    np.testing.assert_allclose(grid.v[~inside, 0], end.v[0, 0] + end.a[0, 0] * tau)


def _sine(times):
    from flatloops.trajectories import Reference

    w = 2 * np.pi
    return Reference(np.sin(w * times)[:, None], (w * np.cos(w * times))[:, None],
                     (-w * w * np.sin(w * times))[:, None])


@pytest.mark.parametrize("system", ["arm", *(pytest.param(s, marks=pytest.mark.ci)  # those in .ci/run
                                            for s in ("ur5", "panda"))])
def test_mpc_tracks_better_than_ctc_at_its_rate_and_within_2x_of_ctc_at_1khz(system):
    # 5 s: two seconds of steady part (t >= 3 s); the committed suite has the 10-s runs
    mpc = run_case(system, 3, 5.0, rate=100.0, controller="mpc")
    slow_ctc = run_case(system, 3, 5.0, rate=100.0, controller="ctc")
    fast_ctc = run_case(system, 3, 5.0, controller="ctc")
    assert mpc.run.status == "ok"
    assert mpc.metrics.rms_e13 < slow_ctc.metrics.rms_e13
    assert mpc.metrics.rms_e13 < 2 * fast_ctc.metrics.rms_e13
    solver = mpc.run.compute.statuses
    assert sum(solver.values()) == len(mpc.run.t)  # a solve at every 100 Hz instant, each reported


@pytest.mark.parametrize("system, traj", [("arm", 3), ("auv", 3), ("ur5", 4)])
def test_under_saturation_mpc_plans_within_the_limits_and_the_limits_bite(system, traj):
    started = start_case(system, traj, 2.0, controller="mpc", scenarios=("saturation",))
    with started.case.plant:  # (closed: its callbacks unregistered)
        limits = np.asarray(started.law.setup.system.u_limits)
    result = run_case(system, traj, 2.0, controller="mpc", scenarios=("saturation",))
    u = result.run.u  # the controller's own inputs, before the plant's clamp
    assert result.run.status == "ok"
    assert np.all(np.abs(u) <= limits * (1 + 1e-12))
    assert np.any(np.abs(u) >= limits * (1 - 1e-6))  # the box is active: the test can fail
    ctc = run_case(system, traj, 2.0, controller="ctc", scenarios=("saturation",))
    assert np.any(np.abs(ctc.run.u) > limits * 1.01)  # a law that ignores them asks for more


def test_without_riccati_feedback_the_plan_alone_is_applied_and_differs_under_mismatch():
    on = run_case("arm", 3, 2.0, controller="mpc", scenarios=("mismatch",))
    off = run_case("arm", 3, 2.0, controller="mpc", scenarios=("mismatch",), params={"riccati": 0.0})
    u_on, u_off = on.run.u, off.run.u
    np.testing.assert_array_equal(u_on[0], u_off[0])  # the first solve is the same
    assert not np.array_equal(u_on[1:10], u_off[1:10])  # feedback between the solves
    assert np.all(u_off[1:10] == u_off[0])  # the plan's torque held over the 10 ms knot


BAD = [
    (["--param", "horizon=0.005"],
     "parameter horizon = 0.005 s is not allowed: it must be a whole number (>= 1) of knots of 10 ms"),
    (["--param", "solve_rate=2000"],
     "parameter solve_rate = 2000 Hz is not allowed: it must be a divisor of the control rate, 1000 Hz "
     "(at most it; e.g. 100)"),
    (["--param", "solve_rate=300"],
     "parameter solve_rate = 300 Hz is not allowed: it must be a divisor of the control rate, 1000 Hz "
     "(at most it; e.g. 100)"),
    (["--param", "solver=osqp"],
     "parameter solver = 'osqp' is not allowed: it must be one of box-fddp, fddp on arm"),
    (["--param", "knot=0.003"],
     "parameter knot = 0.003 s is not allowed: it must be a multiple of the control period (1 ms) that "
     "divides the solve period (10 ms)"),
    (["--param", "iterations=0.5"],
     "parameter iterations = 0.5 is not allowed: it must be a whole number from 1 to 1000"),
    (["--param", "riccati=2"],
     "parameter riccati = 2 is not allowed: it must be 0 (the plan's inputs alone) or 1 (the solver's "
     "feedback between solves)"),
]


@pytest.mark.parametrize("argv, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_mpc_parameters_are_one_line_and_exit_2(tmp_path, argv, message):
    proc = run_bench("arm", "--traj", "3", "--controller", "mpc", "--no-record", *argv, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"bench: error: {message}"


def test_riccati_feedback_on_the_auv_and_its_solver_are_refused_naming_the_system(tmp_path):
    proc = run_bench("auv", "--traj", "3", "--controller", "mpc", "--param", "riccati=1", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("bench: error: parameter riccati = 1 is not allowed: it must be 0 on "
                                   "auv (its solver, casadi, gives no feedback gains)")
    proc = run_bench("auv", "--traj", "3", "--controller", "mpc", "--param", "solver=box-fddp", cwd=tmp_path)
    assert proc.stderr.strip().endswith("it must be one of qrqp, ipopt on auv")


def test_without_the_extra_mpc_says_what_to_install(monkeypatch):
    from flatloops.controllers import mpc_crocoddyl

    monkeypatch.setattr(mpc_crocoddyl, "crocoddyl", None)
    with pytest.raises(InvalidParameter, match=r"'mpc' on arm needs crocoddyl, which is not installed: "
                                               r'pip install "flatloops\[mpc\]"'):
        resolve("mpc").build(Setup.of("arm"))


def test_mpc_is_not_in_the_default_suite_but_is_a_registered_controller():
    from bench.suite import default_controllers
    from flatloops.controllers import CONTROLLERS

    assert "mpc" in CONTROLLERS and "mpc" not in default_controllers()
    assert resolve("mpc").supports("auv") and not resolve("mpc").supports("flexarm")


def test_ipopt_solves_the_same_nmpc_problem():
    qrqp = run_case("auv", 3, 3.0, controller="mpc")
    ipopt = run_case("auv", 3, 3.0, controller="mpc", params={"solver": "ipopt", "iterations": 50})
    assert ipopt.run.status == "ok"
    # the cold solves converge to one optimum: the first inputs agree
    np.testing.assert_allclose(ipopt.run.u[0], qrqp.run.u[0], rtol=1e-4, atol=1e-3)


def test_mpc_runs_through_the_command_line_and_evaluate_with_the_rows_of_run_case(tmp_path):
    proc = run_bench("arm", "--traj", "3", "--controller", "mpc", "--duration", "0.5", "--no-record",
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "controller mpc" in proc.stdout and "controller step [us]" in proc.stdout
    from flatloops.runner.evaluation import evaluate, run_row
    from flatloops.util.compute_time import without_timing

    (row,) = evaluate("mpc", "arm", trajectories=[3], duration=0.5)
    alone = run_row({"system": "arm", "controller": "mpc", "scenario": "nominal", "trajectory": 3, "seed": 0},
                    duration=0.5)
    assert without_timing(row) == without_timing(alone)
    assert row["compute"]["solver"]["status"] == {"converged": 1, "max_iter": 50}  # 100 Hz over 0.5 s
