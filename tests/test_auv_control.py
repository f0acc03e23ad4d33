"""Successive loops on the MuJoCo AUV: decay rates, V, thresholds, x46* derivative, isolation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench.thresholds import violations
from conftest import run_bench
from flatloops.controllers import ControlOutput, Setup, SuccessiveLoops
from flatloops.method import Gains, lyapunov_gain_condition
from flatloops.method.kinematics import PlanarYaw
from flatloops.models import AUVModel
from flatloops.plants import AUVPlant
from flatloops.runner.case import run_case
from flatloops.runner.metrics import compute_metrics
from flatloops.runner.sim import simulate
from flatloops.systems import SYSTEMS

AUV = SYSTEMS.get("auv")


class NoRotationRate(PlanarYaw):
    """Drops d(R^T)/dt w from the derivative of the virtual control."""

    def pull_back(self, x13, x46, w, w_dot):
        rt = self.matrix(x13).T
        return rt @ w, rt @ w_dot


class NoCoriolis(AUVModel):
    """Forgets the added-mass Coriolis terms and the Munk moment."""

    def input_for(self, x13, x46, x46_dot):
        p, (u, v, r), a = self.params, x46, x46_dot
        return np.array([p.Mu * a[0] + p.Xu * u + p.Du * u * abs(u),
                         p.Mv * a[1] + p.Yv * v + p.Dv * v * abs(v),
                         p.Mr * a[2] + p.Nr * r + p.Dr * r * abs(r)])


class DroppedRateTerm(SuccessiveLoops):
    """x46*' taken as R^T xd'' (a wrong derivative)."""

    def step(self, t, x13, x46, ref):
        p, v, a = ref
        k1, k2 = self.gains.k1, self.gains.k2
        e13 = x13 - p
        rt = self.model.stage1.matrix(x13).T
        x46_star = rt @ (v - k1 * e13)
        e46 = x46 - x46_star
        u = self.model.input_for(x13, x46, rt @ a - k2 * e46)
        return ControlOutput(u, x46_star, rt @ a, 0.5 * (e13 @ e13 + e46 @ e46))


K1 = np.array([0.5, 0.8, 1.2])
K2 = np.array([8.0, 8.0, 8.0])


def station_keeping(controller_cls=SuccessiveLoops):
    controller = controller_cls(Setup.for_model(AUVModel(), Gains.of(K1, K2, 3)))
    with AUVPlant() as plant:
        return simulate(plant, controller, AUV.trajectory(1, plant), duration=14.0, rate=1000.0)


def decay_rates(run, window=(2.0, 14.0), floor=1e-7):
    rates = []
    for i in range(3):
        e = np.abs(run.e13[:, i])
        use = (run.t >= window[0]) & (run.t <= window[1]) & (e > floor)
        rates.append(-np.polyfit(run.t[use], np.log(e[use]), 1)[0])
    return np.array(rates)


def test_e13_decays_at_rate_k1_on_every_axis():
    np.testing.assert_allclose(decay_rates(station_keeping()), K1, rtol=0.10)


def test_decay_check_catches_a_wrong_derivative():
    rates = decay_rates(station_keeping(DroppedRateTerm))
    assert np.any(np.abs(rates - K1) > 0.10 * K1)


@pytest.mark.parametrize("number", range(1, 9))
def test_lyapunov_function_never_increases(nominal_auv_runs, number):
    result = nominal_auv_runs[number]
    assert lyapunov_gain_condition(result.gains)
    assert result.metrics.status == "ok" and result.metrics.V_monotone
    assert result.metrics.V_floor < 1e-6 * result.run.lyapunov[0]


@pytest.mark.parametrize("number", range(1, 9))
def test_ci_thresholds_hold(nominal_auv_runs, number):
    assert violations(nominal_auv_runs[number].metrics, "auv", number) == []


@pytest.mark.parametrize("mutant", ["no rotation rate", "no coriolis"])
def test_ci_thresholds_catch_a_broken_controller(mutant):
    model = NoCoriolis() if mutant == "no coriolis" else AUVModel()
    if mutant == "no rotation rate":
        model.stage1 = NoRotationRate()
    controller = SuccessiveLoops(Setup.for_model(model, Gains.of(AUV.k1, AUV.k2, 3)))
    with AUVPlant() as plant:
        run = simulate(plant, controller, AUV.trajectory(3, plant), 40.0, 1000.0)
    assert violations(compute_metrics(run, AUV.steady_after), "auv", 3) != []


@pytest.mark.parametrize("system, number", [("auv", 3), ("auv", 5), ("arm", 7)])
def test_virtual_control_derivative_matches_finite_difference(system, number):
    """Along a simulated closed-loop trajectory, d/dt x46* by central differences of the
    recorded x46* equals the analytic x46*' the law used."""
    run = run_case(system, number, duration=8.0).run
    fd = (run.x46_star[2:] - run.x46_star[:-2]) / (2 * run.period)
    scale = np.abs(run.x46_star_dot).max()
    assert np.abs(fd - run.x46_star_dot[1:-1]).max() < 1e-3 * scale


def test_arm_and_auv_in_one_process_match_separate_processes(tmp_path):
    separate = {}
    for system, number in (("arm", 3), ("auv", 4)):
        out = tmp_path / f"{system}.json"
        proc = run_bench(system, "--traj", str(number), "--duration", "6", "--no-record", "--json",
                         str(out), cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        separate[system] = json.loads(out.read_text())["metrics"]
    with AUVPlant():  # an AUV callback installed while the arm runs
        arm = run_case("arm", 3, duration=6.0).metrics.as_dict()
    auv = run_case("auv", 4, duration=6.0).metrics.as_dict()
    arm_again = run_case("arm", 3, duration=6.0).metrics.as_dict()
    for together, alone in ((arm, separate["arm"]), (auv, separate["auv"]), (arm_again, separate["arm"])):
        assert json.loads(json.dumps(together)) == alone
