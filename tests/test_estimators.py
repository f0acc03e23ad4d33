"""The estimators against their own theory: the vehicles' EKF is consistent (its normalised
estimation error squared in the chi-square band over Monte-Carlo runs), and the flat Kalman
filter follows the arm better than a model-free one."""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np
import pytest

from flatloops.controllers.base import system_info
from flatloops.estimators import EstimatorSetup, VehicleEKF
from flatloops.parameters.sensors import SENSORS
from flatloops.runner.case import run_case
from flatloops.sensing.stage import SensingStage
from flatloops.systems import SYSTEMS


def chi_square_quantile(p_z: float, dof: int) -> float:
    """The chi-square quantile of ``dof`` degrees of freedom at the normal quantile ``p_z``
    (Wilson and Hilferty's approximation, within 0.1 % here: dof >= 240)."""
    a = 2.0 / (9.0 * dof)
    return dof * (1.0 - a + p_z * math.sqrt(a)) ** 3


def monte_carlo_nees(system: str, copies: int = 40, seconds: float = 8.0, period: float = 1e-3,
                     seed: int = 0):
    """The average NEES of (x13, x46) over ``copies`` runs every 0.25 s: the truth the EKF's own
    discrete model driven by white noise of its own process covariance (Bar-Shalom et al. 2001,
    sec. 5.4), read by the system's sensors (their latencies, dropouts and biases)."""
    sys_ = SYSTEMS.get(system)
    sensors = SENSORS[system]
    n = sys_.n
    rng = np.random.default_rng(seed)
    x13, x46 = np.zeros((copies, n)), np.zeros((copies, n))
    x46[:, 0] = 0.2
    table = MappingProxyType({s.name: s for s in sensors})
    setups = [EstimatorSetup(system_info(sys_, 1 / period), sys_.make_model(), table, period,
                             (x13[i].copy(), x46[i].copy())) for i in range(copies)]
    ekf = VehicleEKF(setups[0], setups)
    steps = round(seconds / period)
    stage = SensingStage(sensors, steps, period, [seed * 1000 + i for i in range(copies)])
    noise = np.sqrt(np.diag(ekf.Q)[: 2 * n] * period)
    m = len(sys_.u_labels)
    s = np.concatenate([x13, x46, np.zeros((copies, ekf.nx - 2 * n))], axis=1)
    u = np.zeros((copies, m))
    averages = []
    for k in range(steps + 1):
        if k > 0:
            s = s + period * ekf.dynamics(s, u)
            s[:, : 2 * n] += noise * rng.standard_normal((copies, 2 * n))
        est13, est46, cov = ekf.rows(k * period, stage.read(k, s[:, :n], s[:, n:2 * n]), u)
        if k % 250 == 0 and k > 0:
            error = np.concatenate([est13 - s[:, :n], est46 - s[:, n:2 * n]], axis=1)
            nees = np.einsum("ci,ci->c", error, np.linalg.solve(cov, error[:, :, None])[:, :, 0])
            averages.append(nees.mean())
        thrust = np.array([5.0, 2.0, 0.2]) if system == "auv" else np.full(m, 2.0)
        u = np.tile(thrust, (copies, 1)) * (1.0 + 0.5 * math.sin(0.5 * k * period))
    return np.array(averages), 2 * n, copies


@pytest.mark.parametrize("system", ["auv", "rov"])
def test_the_vehicle_ekf_is_consistent_its_nees_in_the_chi_square_band(system):
    averages, dof, copies = monte_carlo_nees(system)
    z = 2.5758293035489  # the two-sided 99 % band
    low = chi_square_quantile(-z, dof * copies) / copies
    high = chi_square_quantile(z, dof * copies) / copies
    inside = (averages > low) & (averages < high)
    assert inside.mean() >= 0.9, (low, high, averages)  # 32 instants: a few may leave a 99 % band
    assert abs(averages.mean() / dof - 1) < 0.1, averages.mean()


def test_without_latency_handling_the_late_dvl_would_make_it_overconfident():
    """The same test can fail: fusing the DVL's 0.19-s-late readings as if they were of now (no
    Larsen step) leaves the ROV's NEES ~10 % high (measured 13.2 of 12, a quarter of the
    instants out of the band)."""
    import flatloops.estimators.ekf as ekf_module

    original = ekf_module.VehicleEKF.late_update

    def as_if_now(self, name, arrivals, use, step):  # the innovation of the past, the gain of now
        m = self.waiting.get(step)
        if m is not None:
            m[0], m[1] = self.P.copy(), np.broadcast_to(self.eye, self.P.shape).copy()
        original(self, name, arrivals, use, step)

    ekf_module.VehicleEKF.late_update = as_if_now
    try:
        averages, dof, _ = monte_carlo_nees("rov")
    finally:
        ekf_module.VehicleEKF.late_update = original
    assert averages.mean() / dof > 1.05


def test_the_flat_kalman_filter_follows_the_arm_better_than_the_model_free_ones():
    errors = {name: run_case("arm", 3, duration=6.0, scenarios=("sensing",), estimator=name).metrics
              .est_rms_e46 for name in ("filtered-difference", "joint-kf", "flat-kf")}
    assert errors["flat-kf"] < 0.2 * min(errors["filtered-difference"], errors["joint-kf"]), errors


def test_the_joint_kalman_filters_gain_converges_to_the_riccati_steady_state():
    """``joint-kf`` on the arm's 1 kHz encoders: after a few seconds of readings its gains are the
    steady-state gains of the discrete Riccati equation of its model, Kalata's closed form of the
    alpha-beta filter (Bar-Shalom et al. 2001, sec. 6.5.3) for its acceleration and reading variances."""
    from flatloops.estimators import JointKalman
    from flatloops.parameters.sensors import ENCODER_RESOLUTION

    period = 1e-3
    sys_ = SYSTEMS.get("arm")
    sensors = MappingProxyType({s.name: s for s in SENSORS["arm"]})
    x0 = (np.zeros(3), np.zeros(3))
    kf = JointKalman(EstimatorSetup(system_info(sys_, 1 / period), sys_.make_model(), sensors, period, x0))
    stage = SensingStage(SENSORS["arm"], 4000, period, [0])
    for k in range(4001):
        kf.rows(k * period, stage.read(k, np.full((1, 3), 0.3), np.zeros((1, 3))), np.zeros((1, 3)))
    sigma_a, sigma_w = kf.param("accel_std"), ENCODER_RESOLUTION / math.sqrt(12)
    lam = sigma_a * period**2 / sigma_w
    root = math.sqrt(lam * lam + 8 * lam)
    alpha = -(lam * lam + 8 * lam - (lam + 4) * root) / 8
    beta = (lam * lam + 4 * lam - lam * root) / 4
    assert np.allclose(kf.kf.gain[0], alpha, rtol=1e-9)
    assert np.allclose(kf.kf.gain[1], beta / period, rtol=1e-9)
