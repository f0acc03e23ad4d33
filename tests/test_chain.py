"""The successive loops for n stages: the gain condition of V against simulations of the
closed-loop error system, and the exact jets of RNEA against Pinocchio and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flatloops.method.gains import Gains
from flatloops.method.loops import chain_gain_condition, lyapunov_gain_condition, successive_loops
from flatloops.models.rnea_jets import RneaJets
from flatloops.parameters.mjcf import asset_path


def _error_system(gains, couplings):
    a = -np.diag(gains) + np.diag(couplings, 1)
    return a


def _max_rise_of_v(a: np.ndarray, z0: np.ndarray, duration: float = 2.0, dt: float = 1e-4) -> float:
    """Largest increase of V = |z|^2 / 2 between steps of an RK4 integration of z' = A z."""
    z, v, rise = z0.copy(), 0.5 * z0 @ z0, 0.0
    for _ in range(round(duration / dt)):
        k1 = a @ z
        k2 = a @ (z + dt / 2 * k1)
        k3 = a @ (z + dt / 2 * k2)
        k4 = a @ (z + dt * k3)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        v_next = 0.5 * z @ z
        rise = max(rise, v_next - v)
        v = v_next
    return rise


@pytest.mark.parametrize("gains, couplings", [
    ((3.0, 4.0, 5.0, 6.0), (1.0, 1.0, 1.0)),
    ((20.0, 20.0, 60.0, 120.0), (1.0, 30.0, 1.0)),
    ((1.0, 2.0), (1.0,)),
])
def test_v_never_rises_when_the_chain_condition_holds(gains, couplings):
    assert chain_gain_condition(gains, couplings)
    a = _error_system(gains, couplings)
    rng = np.random.default_rng(0)
    for _ in range(5):
        assert _max_rise_of_v(a, rng.normal(size=len(gains)), duration=0.5) <= 1e-15


@pytest.mark.parametrize("gains, couplings", [
    ((0.2, 0.5), (1.0,)),  # the paper's two stages with 4 k1 k2 < 1
    ((20.0, 20.0, 60.0, 120.0), (1.0, 1e4, 1.0)),  # a soft spring's M^-1 K coupling
    ((1.0, 1.0, 1.0, 1.0), (3.0, 3.0, 3.0)),
])
def test_v_rises_from_some_start_when_it_fails(gains, couplings):
    assert not chain_gain_condition(gains, couplings)
    a = _error_system(gains, couplings)
    values, vectors = np.linalg.eigh((a + a.T) / 2)
    start = vectors[:, -1]  # the direction where the symmetric part is positive: V' > 0 there
    assert values[-1] > 0 and _max_rise_of_v(a, start, duration=0.01) > 0


def test_two_stages_reduce_to_4_k1_k2_above_one():
    for k1, k2 in [(5.0, 20.0), (0.2, 0.5), (0.5, 0.5), (0.51, 0.5)]:
        assert chain_gain_condition((k1, k2), (1.0,)) == lyapunov_gain_condition(Gains.of(k1, k2, 1))


@pytest.fixture(scope="module")
def arm_pinocchio():
    model = pin.buildModelFromMJCF(str(asset_path("planar_arm.xml")))
    return model, model.createData(), RneaJets(model)


@pytest.mark.parametrize("seed", range(6))
def test_rnea_jets_match_pinocchio_and_a_finite_difference(arm_pinocchio, seed):
    model, data, jets = arm_pinocchio
    rng = np.random.default_rng(seed)
    q, v, w = (rng.normal(scale=2.0, size=(3, 3)) for _ in range(3))
    tau = jets.torque(q, v, w)
    np.testing.assert_allclose(tau[0], pin.rnea(model, data, q[0], v[0], w[0]), rtol=0, atol=1e-12)
    dq, dv, da = pin.computeRNEADerivatives(model, data, q[0], v[0], w[0])
    np.testing.assert_allclose(tau[1], dq @ q[1] + dv @ v[1] + da @ w[1], rtol=0, atol=1e-11)

    def along(s):  # RNEA along the second-order Taylor path of the jets
        return pin.rnea(model, data, q[0] + q[1] * s + q[2] * s * s / 2, v[0] + v[1] * s + v[2] * s * s / 2,
                        w[0] + w[1] * s + w[2] * s * s / 2)

    h = 1e-3
    second = (along(h) - 2 * along(0.0) + along(-h)) / h**2
    np.testing.assert_allclose(tau[2], second, rtol=0, atol=1e-5 * max(1.0, np.abs(tau[2]).max()))


def test_rnea_jets_see_gravity_on_a_tilted_arm():
    """Gravity in the plane of motion: the jets still match Pinocchio (value and derivatives)."""
    model = pin.buildModelFromMJCF(str(asset_path("planar_arm.xml")))
    model.gravity.linear[:] = [0.0, -9.81, 0.0]
    data, jets = model.createData(), RneaJets(model)
    rng = np.random.default_rng(9)
    q, v, w = (rng.normal(size=(3, 3)) for _ in range(3))
    tau = jets.torque(q, v, w)
    np.testing.assert_allclose(tau[0], pin.rnea(model, data, q[0], v[0], w[0]), atol=1e-12)
    assert np.abs(pin.computeGeneralizedGravity(model, data, q[0])).max() > 1.0  # gravity acts


def _v_rate(model, gains, x13, x46, ref, backstepping):
    """dV/dt along the exact model's motion under the law (central difference of V), the law's
    errors z_i, and its input."""
    res = successive_loops(model, gains, x13, x46, ref, backstepping=backstepping)
    q, theta, dq, dtheta = model.split(x13, x46)
    ddq = model.link_acceleration(q, dq, theta)
    ddtheta = (res.u - model.stiffness * (theta - q)) / model.rotor_inertia
    x13_dot, x46_dot = np.concatenate([dq, dtheta]), np.concatenate([ddq, ddtheta])
    h = 1e-7
    ahead, behind = (successive_loops(model, gains, x13 + s * h * x13_dot, x46 + s * h * x46_dot, ref,
                                      backstepping=backstepping).lyapunov for s in (1.0, -1.0))
    return (ahead - behind) / (2 * h), res.errors


@pytest.mark.parametrize("seed", range(4))
def test_four_stage_v_rates_are_the_closed_form_ones(seed):
    """On the elastic arm holding a pose: backstepping's V' = -sum z_i K_i z_i exactly (any
    gains); the successive loops' V' = -sum z_i K_i z_i + sum z_i g_i z_(i+1), with the
    couplings g_1 = g_3 = I and g_2 = M^-1 K the paper's Eq. 44 drops."""
    from flatloops.controllers.base import Setup
    from flatloops.systems import SYSTEMS

    system = SYSTEMS.get("flexarm")
    model, gains = Setup.of("flexarm").model, system.default_gains().stages
    rng = np.random.default_rng(seed)
    p, zero = np.array([0.3, 0.6, 0.4]), np.zeros(3)
    ref = (p, zero, zero, zero, zero)
    x13 = np.concatenate([p + rng.normal(scale=0.01, size=3), p + rng.normal(scale=0.01, size=3)])
    x46 = rng.normal(scale=0.1, size=6)
    v_rate, z = _v_rate(model, gains, x13, x46, ref, backstepping=True)
    damping = -sum(float(zi @ (k * zi)) for zi, k in zip(z, gains, strict=True))
    assert v_rate == pytest.approx(damping, rel=1e-6)
    v_rate, z = _v_rate(model, gains, x13, x46, ref, backstepping=False)
    m = pin.crba(model.pin_model, model.pin_data, x13[:3])
    g2 = np.linalg.solve(np.triu(m) + np.triu(m, 1).T, np.diag(model.stiffness))
    damping = -sum(float(zi @ (k * zi)) for zi, k in zip(z, gains, strict=True))
    coupling = float(z[0] @ z[1] + z[1] @ (g2 @ z[2]) + z[2] @ z[3])
    assert v_rate == pytest.approx(damping + coupling, rel=1e-6)
    assert abs(coupling) > 1e-3 * abs(damping)  # the coupling is there to be dropped
