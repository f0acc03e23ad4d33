"""The robust controllers (flatness-i, flatness-dob, smc, adaptive) against what their design
promises: a constant input disturbance rejected, the disturbance estimate on the truth, the
adaptive law's Lyapunov identity and parameter convergence, chattering bounded by the layer."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from flatloops.controllers import Setup, SlotineLi
from flatloops.controllers.adaptive import dynamic_parameters, slotine_li_regressor
from flatloops.errors import InvalidParameter
from flatloops.method.observers import ExtendedStateObserver
from flatloops.runner.case import prepare_case, run_case
from flatloops.systems import SYSTEMS
from flatloops.trajectories.base import Reference


def _final_error(result, seconds: float = 1.0) -> float:
    run = result.run
    return float(np.abs(run.e13[run.t >= run.t[-1] - seconds]).max())


@pytest.mark.parametrize("system", ["arm", pytest.param("auv", marks=pytest.mark.ci), "ur5", "flexarm"])
@pytest.mark.parametrize("controller", ["flatness-i", "flatness-dob"])
def test_a_constant_input_disturbance_leaves_no_steady_state_error(system, controller):
    """Regulation (trajectory 1) under the bias scenario: flatness keeps an offset; integral
    action and the disturbance estimate remove it, to below 1e-6 of that offset (or the
    round-off floor, 1e-12) by the end of the run."""
    plain = run_case(system, 1, scenarios=("bias",))
    robust = run_case(system, 1, controller=controller, scenarios=("bias",))
    assert plain.run.status == robust.run.status == "ok"
    offset = _final_error(plain)
    assert offset > 1e-3  # the disturbance matters
    assert _final_error(robust) < max(1e-6 * offset, 1e-12)
    assert robust.metrics.bias_e13 < 1e-3 * plain.metrics.bias_e13


def _estimates(system, trajectory, scenarios):
    result = run_case(system, trajectory, controller="flatness-dob", scenarios=scenarios)
    run = result.run
    steady = run.t >= result.system.steady_after
    return run, run.estimates["input_disturbance"], steady


@pytest.mark.parametrize("system, trajectory", [("arm", 1), ("ur5", 1), ("arm", 3), ("ur5", 4)])
def test_the_disturbance_estimate_converges_to_the_injected_bias(system, trajectory):
    """At rest (regulation) the estimate is the bias to 1e-6. Along a moving reference the
    observer estimates sigma = g(q) d, which moves with q (g = M^-1), and lags it; it also
    lumps in what the zero-order hold does (the estimate of a nominal run is not zero): within
    5 % of the bias."""
    run, estimate, steady = _estimates(system, trajectory, ("bias",))
    assert np.abs(estimate[0]).max() == 0.0  # it starts knowing nothing
    error = np.abs(estimate[steady] - run.input_bias).max() / np.abs(run.input_bias).max()
    assert error < (1e-6 if trajectory == 1 else 0.05), error


@pytest.mark.parametrize("system", [pytest.param("auv", marks=pytest.mark.ci), "flexarm"])
def test_with_a_constant_input_gain_the_estimate_sees_exactly_the_injected_bias(system):
    """The AUV's and the elastic arm's last stages have a constant g (1/M, 1/J): the lumped
    disturbance of the bias run is that of the nominal run plus g d exactly, so the two
    estimates differ by the bias to round-off, on a moving reference."""
    biased, with_bias, steady = _estimates(system, 3, ("bias",))
    _, without, _ = _estimates(system, 3, ("nominal",))
    difference = with_bias[steady] - without[steady] - biased.input_bias
    assert np.abs(difference).max() < 1e-9 * np.abs(biased.input_bias).max()


def test_the_observer_converges_on_a_constant_disturbance_at_its_bandwidth():
    """x' = a + sigma with sigma constant, sampled every period: the estimate converges to
    sigma, and the bandwidth sets how fast (four times the bandwidth: far closer after the same
    time)."""
    def error_after(w, steps=100, period=1e-3):
        sigma, rate = np.array([0.7, -1.3]), np.array([0.2, 0.1])
        obs, x = ExtendedStateObserver(2, w, period), np.zeros(2)
        for _ in range(steps):
            obs.update(x, rate)
            x = x + period * (rate + sigma)  # exact: the rate is constant over the period
        return np.abs(obs.sigma_hat - sigma).max() / np.abs(sigma).max()

    assert error_after(50.0, steps=2000) < 1e-9
    assert error_after(200.0) < 1e-3 * error_after(50.0)


def test_an_observer_at_or_above_the_nyquist_rate_is_refused():
    with pytest.raises(InvalidParameter, match="Nyquist"):
        ExtendedStateObserver(3, np.pi / 1e-2, 1e-2)


def test_flatness_i_holds_the_integral_while_saturated():
    result = run_case("arm", 6, controller="flatness-i", scenarios=("saturation", "bias"))
    run = result.run
    integral, limits = run.estimates["integral"], run.u_limits
    saturated = np.any(np.abs(run.u) >= limits, axis=1)
    assert saturated.sum() > 10  # the case exercises the anti-windup
    held = np.nonzero(saturated[:-1])[0]
    np.testing.assert_array_equal(integral[held + 1], integral[held])  # no integration then
    moving = np.nonzero(~saturated[:-1])[0]
    assert np.any(integral[moving + 1] != integral[moving])


def test_flatness_i_keeps_the_nominal_poles():
    """Regulation with the exact model: the integral stage adds the pole -k0, and the error
    decays at the slowest of -k0, -k1 (here k0 = k1/2, so at k0), measured on the log slope."""
    k0 = 2.5
    result = run_case("arm", 1, duration=6.0, controller="flatness-i", params={"k0": k0})
    t, e = result.run.t, np.abs(result.run.e13).max(axis=1)
    window = (t > 3.0) & (t < 5.0)
    slope = np.polyfit(t[window], np.log(e[window]), 1)[0]
    assert slope == pytest.approx(-k0, rel=0.1)  # t e^{-k0 t} on the tail: within 10 %


# --- Slotine-Li -------------------------------------------------------------------------------

def _perturbed(model: pin.Model, rng) -> pin.Model:
    true = model.copy()
    for i in range(1, true.njoints):
        inertia = true.inertias[i]
        true.inertias[i] = pin.Inertia(inertia.mass * rng.uniform(0.7, 1.3),
                                       inertia.lever * rng.uniform(0.8, 1.2),
                                       inertia.inertia * rng.uniform(0.7, 1.3))
    return true


@pytest.mark.parametrize("system", ["arm", "ur5"])
def test_slotine_li_v_falls_at_the_rate_the_law_predicts(system):
    """V = s'Ms/2 + e_theta' e_theta / (2 gamma) along the true motion: dV/dt = -k2 s' M0 s for
    any parameter error, with dM/dt = C + C^T from Pinocchio (independent of the regressor)."""
    sys_ = SYSTEMS.get(system)
    setup = Setup.of(sys_)
    rng = np.random.default_rng(4)
    true = _perturbed(setup.model.pin_model, rng)
    data = true.createData()
    theta_true = dynamic_parameters(true)
    for _ in range(5):
        law = SlotineLi(setup)
        law.theta = law.theta + rng.normal(scale=0.05, size=law.theta.size)  # some estimate
        n = sys_.n
        q, dq = rng.normal(scale=0.5, size=n), rng.normal(size=n)
        ref = Reference(*(rng.normal(scale=0.5, size=n) for _ in range(3)))
        theta_hat = law.theta.copy()
        out = law.step(0.0, q, dq, ref)
        theta_rate = (law.theta - theta_hat) / law.period  # the law's d theta / dt
        ddq = pin.aba(true, data, q, dq, out.u)
        dq_r, ddq_r = out.x46_star, out.x46_star_dot
        s, ds = dq - dq_r, ddq - ddq_r
        m = pin.crba(true, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        c = pin.computeCoriolisMatrix(true, data, q, dq)
        v_dot = s @ m @ ds + 0.5 * s @ (c + c.T) @ s + (theta_hat - theta_true) @ theta_rate / law.gamma
        expected = -law.k2[0] * s @ law.mass_matrix(q) @ s
        assert v_dot == pytest.approx(expected, rel=1e-8, abs=1e-10)
        assert expected < 0


def _mujoco_mass(plant, q):
    data = mujoco.MjData(plant.model)
    data.qpos[plant.qpos_index] = q
    mujoco.mj_forward(plant.model, data)
    full = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, data, full)
    return full[np.ix_(plant.dof_index, plant.dof_index)]


def _with_parameters(model: pin.Model, theta: np.ndarray) -> pin.Model:
    out = model.copy()
    for i in range(1, out.njoints):
        out.inertias[i] = pin.Inertia.FromDynamicParameters(theta[10 * (i - 1): 10 * i])
    return out


def test_slotine_li_parameters_converge_on_the_arm_with_its_payload():
    """Mismatch (0.1 kg payload, inertias x1.2/0.8/1.2), trajectory 4 (three frequencies:
    persistently exciting), 40 s: the estimate's error in the identifiable directions (the row
    space of the regressor along the run) falls to below a fifth, steadily."""
    system = SYSTEMS.get("arm")
    case = prepare_case(system, 4, scenarios=("mismatch",))
    nominal = system.make_model().pin_model
    theta_true = case.plant.inertial_parameters(nominal)
    true = _with_parameters(nominal, theta_true)
    data = true.createData()
    for q in np.random.default_rng(0).normal(size=(3, 3)):  # the truth is MuJoCo's: same M
        m = pin.crba(true, data, q)
        np.testing.assert_allclose(np.triu(m) + np.triu(m, 1).T, _mujoco_mass(case.plant, q), atol=1e-12)
    case.plant.close()
    result = run_case("arm", 4, duration=40.0, controller="adaptive", scenarios=("mismatch",))
    run, estimate = result.run, result.run.estimates["parameters"]
    scratch = nominal.createData()
    rows = np.vstack([slotine_li_regressor(nominal, scratch, run.x13[k], run.x46[k], run.x46_star[k],
                                           run.x46_star_dot[k]) for k in range(0, len(run.t), 50)])
    _, sv, vt = np.linalg.svd(rows, full_matrices=False)
    basis = vt[sv > 1e-8 * sv[0]]
    samples = np.linspace(0, len(run.t) - 1, 5, dtype=int)
    error = [np.linalg.norm(basis @ (estimate[k] - theta_true)) for k in samples]
    assert error[-1] < 0.2 * error[0], error
    assert all(b < a for a, b in zip(error[1:], error[2:], strict=False)), error


# --- sliding mode -----------------------------------------------------------------------------

def test_the_boundary_layer_keeps_chattering_bounded():
    """Under measurement noise: the discontinuous law (a layer of 1e-9, the same switching gain)
    switches at the sampling rate; with the default layer the input's total variation is that
    of the linear law with the layer's slope (ctc with K2 + eta/phi), and far below."""
    layered = run_case("arm", 3, controller="smc", scenarios=("noise",), seed=1)
    phi, eta = layered.law.phi, layered.law.eta
    sharp = run_case("arm", 3, controller="smc", scenarios=("noise",), seed=1,
                     params={"boundary_layer": 1e-9, "switching_gain": eta})
    linear = run_case("arm", 3, controller="ctc", scenarios=("noise",), seed=1, k2=20.0 + eta / phi)
    assert sharp.metrics.tv_u > 4 * layered.metrics.tv_u
    assert layered.metrics.tv_u <= 1.01 * linear.metrics.tv_u


def test_smc_inside_the_layer_is_computed_torque_with_the_layer_slope():
    """With the exact model and a layer wide enough never to be left, smc is ctc with
    Kd = K1 + K2 + eta/phi... : compare with ctc given those gains (same torques, round-off)."""
    phi, eta = 10.0, 50.0  # slope eta / phi = 5
    smc = run_case("arm", 3, controller="smc", params={"boundary_layer": phi, "switching_gain": eta})
    k1, k2 = 5.0, 20.0 + eta / phi
    ctc = run_case("arm", 3, controller="ctc", k1=k1, k2=k2)
    np.testing.assert_allclose(smc.run.u, ctc.run.u, rtol=1e-9, atol=1e-9)


# --- metrics, recordings, parameters ----------------------------------------------------------

def test_the_new_metrics_follow_their_definitions():
    """tv_u, saturated and bias_e13 recomputed by hand (loops) from the run's own samples."""
    result = run_case("arm", 6, duration=4.0, controller="flatness-i", scenarios=("saturation", "bias"))
    run, m = result.run, result.metrics
    steady = [k for k, t in enumerate(run.t) if t >= result.system.steady_after - 1e-12]
    variation = sum(abs(run.u[k + 1][i] - run.u[k][i]) for k in steady[:-1] for i in range(3))
    assert m.tv_u == pytest.approx(variation / (run.t[steady[-1]] - run.t[steady[0]]), rel=1e-12)
    applied = run.u[:-1]
    at_limit = sum(any(abs(u[i]) >= (10.0, 5.0, 1.5)[i] * (1 - 1e-12) for i in range(3)) for u in applied)
    assert m.saturated == pytest.approx(at_limit / len(applied), rel=1e-12) and m.saturated > 0
    mean = [sum(run.e13[k][i] for k in steady) / len(steady) for i in range(3)]
    assert m.bias_e13 == pytest.approx(float(np.sqrt(sum(x * x for x in mean))), rel=1e-9)


def test_the_recording_holds_the_estimate_beside_the_injected_truth(tmp_path):
    import rerun as rr

    from flatloops.runner.case import record_case

    result = run_case("arm", 1, duration=1.0, controller="flatness-dob", scenarios=("bias",))
    path = record_case(result, tmp_path / "dob.rrd")
    paths = {c.entity_path for c in rr.chunk.RrdReader(str(path)).stream()}
    assert {f"/arm/estimates/input_disturbance/{i}" for i in (1, 2, 3)} <= paths
    adaptive = run_case("arm", 1, duration=0.5, controller="adaptive", scenarios=("mismatch",))
    path = record_case(adaptive, tmp_path / "adaptive.rrd")
    paths = {c.entity_path for c in rr.chunk.RrdReader(str(path)).stream()}
    assert {f"/arm/estimates/parameters/{i}" for i in (1, 11, 30)} <= paths


def test_a_controller_of_your_own_declares_and_reads_its_parameters():
    from flatloops.controllers import Controller, Parameter

    class Scaled(Controller):
        name = "scaled"
        parameters = {"kp": Parameter("1/s^2", "stiffness", 100.0), "kd": Parameter("1/s", "damping", 20.0)}

        def __init__(self, setup):
            super().__init__(setup)
            self.kp, self.kd = self.param("kp"), self.param("kd")

        def step(self, t, x13, x46, ref):
            return -self.kp * (x13 - ref.p) - self.kd * (x46 - ref.v)

    given = run_case("arm", 1, duration=0.5, controller=Scaled, params={"kp": 400.0})
    assert (given.law.kp, given.law.kd) == (400.0, 20.0)
    assert given.settings()["params"] == {"kp": 400.0}
    with pytest.raises(InvalidParameter, match="has no parameter 'ki'; it takes: kp, kd"):
        run_case("arm", 1, duration=0.5, controller=Scaled, params={"ki": 1.0})

    class Plain:  # not a Controller, declares nothing: takes no parameters
        def __init__(self, setup):
            pass

        def step(self, t, x13, x46, ref):
            return np.zeros(3)

    def plain(setup):
        return Plain(setup)

    with pytest.raises(InvalidParameter, match="has no parameter 'kp'"):
        run_case("arm", 1, duration=0.5, controller=plain, params={"kp": 1.0})
