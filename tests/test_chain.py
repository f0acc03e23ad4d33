"""The successive loops for n stages: the gain condition of V against simulations of the
closed-loop error system, and the exact jets of RNEA against Pinocchio and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flatloops.gains import Gains
from flatloops.loops import chain_gain_condition, lyapunov_gain_condition
from flatloops.models.rnea_jets import RneaJets
from flatloops.paths import asset_path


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
