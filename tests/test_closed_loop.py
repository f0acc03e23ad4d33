"""MuJoCo in the loop: the closed loop behaves as the gains predict (paper Eq. 44-46)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.thresholds import violations
from flatloops.controllers import ControlOutput, Setup, SuccessiveLoops
from flatloops.method import Gains, lyapunov_gain_condition
from flatloops.models import PinocchioArm
from flatloops.runner.case import run_case
from flatloops.runner.metrics import SETTLING_BAND, compute_metrics, settling_time
from flatloops.runner.sim import simulate


class DroppedRateTerm(SuccessiveLoops):
    """A wrong derivative of the virtual control: dx46*/dt taken as xd'' (the -K1 e13' term
    is dropped). Used to show that the checks below can fail."""

    def step(self, t, x13, x46, ref):
        p, v, a = ref
        k1, k2 = self.gains.k1, self.gains.k2
        e13 = x13 - p
        x46_star = v - k1 * e13
        e46 = x46 - x46_star
        u = self.model.input_for(x13, x46, a - k2 * e46)
        return ControlOutput(u, x46_star, a, 0.5 * (e13 @ e13 + e46 @ e46))


class SignError(SuccessiveLoops):
    """The reference velocity fed forward with the wrong sign."""

    def step(self, t, x13, x46, ref):
        return super().step(t, x13, x46, ref._replace(v=-ref.v))


class NoCoriolis(PinocchioArm):
    """A model that forgets C(q, dq): u = M a."""

    def input_for(self, x13, x46, x46_dot):
        return self.mass_matrix(x13) @ x46_dot


def decay_rates(run, window=(0.3, 2.5), floor=1e-6):
    """Fitted -d ln|e13_i| / dt per joint over ``window`` [s] where |e13_i| > floor."""
    rates = []
    for i in range(run.e13.shape[1]):
        e = np.abs(run.e13[:, i])
        use = (run.t >= window[0]) & (run.t <= window[1]) & (e > floor)
        slope = np.polyfit(run.t[use], np.log(e[use]), 1)[0]
        rates.append(-slope)
    return np.array(rates)


def predicted_e13(t, e13_0, e46_0, k1, k2):
    """Continuous-time closed loop with the exact model: e46' = -K2 e46, e13' = -K1 e13 + e46."""
    t = t[:, None]
    return e13_0 * np.exp(-k1 * t) + e46_0 * (np.exp(-k1 * t) - np.exp(-k2 * t)) / (k2 - k1)


K1 = np.array([3.0, 5.0, 8.0])
K2 = np.array([40.0, 40.0, 40.0])


def regulation_run(arm, controller_cls=SuccessiveLoops, model_cls=PinocchioArm):
    from flatloops.parameters.mjcf import asset_path

    plant = arm.make_plant()
    controller = controller_cls(Setup.for_model(model_cls(asset_path("planar_arm.xml")), Gains.of(K1, K2, 3)))
    return simulate(plant, controller, arm.trajectory(1, plant), duration=3.0, rate=1000.0)


def test_e13_decays_at_rate_k1_once_e46_has_died(arm):
    """Eq. 44 in MuJoCo: ln|e13_i| falls with slope -k1_i (per joint, within 10 %)."""
    rates = decay_rates(regulation_run(arm))
    np.testing.assert_allclose(rates, K1, rtol=0.10)


def test_decay_rate_check_catches_a_wrong_derivative(arm):
    rates = decay_rates(regulation_run(arm, DroppedRateTerm))
    assert np.any(np.abs(rates - K1) > 0.10 * K1)


def test_transient_follows_the_continuous_time_error_dynamics(arm):
    run = regulation_run(arm)
    e46_0 = run.e46[0]
    pred = predicted_e13(run.t, run.e13[0], e46_0, K1, K2)
    # sampling at 1 kHz with k2 = 40/s perturbs the transient by a few percent of k2 T
    assert np.abs(run.e13 - pred).max() < 0.01 * np.abs(run.e13[0]).max()


@pytest.mark.parametrize("number", range(1, 9))
def test_settling_time_is_the_one_the_gains_predict(nominal_arm_runs, number):
    result = nominal_arm_runs[number]
    run, gains = result.run, result.gains
    t = np.arange(0, 10, 1e-4)
    pred = predicted_e13(t, run.e13[0], run.e46[0], gains.k1, gains.k2)
    expected = settling_time(t, pred, SETTLING_BAND)
    assert result.metrics.settling_time == pytest.approx(expected, rel=0.05)


@pytest.mark.parametrize("number", range(1, 9))
def test_lyapunov_function_never_increases_on_nominal_runs(nominal_arm_runs, number):
    result = nominal_arm_runs[number]
    assert lyapunov_gain_condition(result.gains)  # 4 k1 k2 > 1 on every joint
    m = result.metrics
    assert m.status == "ok"
    assert m.V_monotone, f"V rose by {m.V_max_rise:.3g} V(0) before reaching its floor"
    assert m.V_floor < 1e-3 * result.run.lyapunov[0]


def test_the_v_floor_is_a_sampling_effect():
    """Four times the control rate shrinks the floor about 16x (it is O(T^2)) and the error 4x."""
    slow, fast = run_case("arm", 3, rate=1000.0), run_case("arm", 3, rate=4000.0)
    assert 10 < slow.metrics.V_floor / fast.metrics.V_floor < 25
    assert 3 < slow.metrics.rms_e13 / fast.metrics.rms_e13 < 5


@pytest.mark.parametrize("number", range(1, 9))
def test_ci_thresholds_hold_on_every_trajectory(nominal_arm_runs, number):
    assert violations(nominal_arm_runs[number].metrics, "arm", number) == []


@pytest.mark.parametrize("number", [3, 7])
@pytest.mark.parametrize("mutant", ["dropped rate term", "no coriolis", "sign error"])
def test_ci_thresholds_catch_a_broken_controller(arm, number, mutant):
    from flatloops.parameters.mjcf import asset_path

    controller_cls, model_cls = {
        "dropped rate term": (DroppedRateTerm, PinocchioArm),
        "no coriolis": (SuccessiveLoops, NoCoriolis),
        "sign error": (SignError, PinocchioArm),
    }[mutant]
    plant = arm.make_plant()
    model = model_cls(asset_path("planar_arm.xml"))
    controller = controller_cls(Setup.for_model(model, Gains.of(arm.k1, arm.k2, 3)))
    run = simulate(plant, controller, arm.trajectory(number, plant), 10.0, 1000.0)
    assert violations(compute_metrics(run), "arm", number) != []


def test_divergence_stops_the_run_and_keeps_the_samples(arm):
    result = run_case("arm", 1, duration=5.0, rate=100.0, k2=5000.0)
    run = result.run
    assert run.status == "diverged"
    assert 0 < run.failure.t < 0.2
    assert "diverged at t = " in str(run.failure)
    assert len(run.t) >= 2 and run.t[-1] <= run.failure.t


@pytest.mark.parametrize("rate, substeps, dt", [(1000, 1, 1e-3), (300, 4, 1 / 1200), (2000, 1, 5e-4)])
def test_physics_step_divides_the_control_period(rate, substeps, dt):
    run = run_case("arm", 1, duration=0.1, rate=rate).run
    assert (run.substeps, run.integrator) == (substeps, "RK4")
    assert run.physics_dt == pytest.approx(dt, rel=1e-12)
