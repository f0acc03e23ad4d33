r"""Baselines for the elastic-joint arm (Spong's model), beside the four-stage successive loops:
what a practitioner would use instead, each with gains matched to the flatness gains.

- ``rigid-ctc``: computed torque for the arm as if it were rigid, on the *motor* side (the rotor
  angle taken for the joint angle; link-side feedback through the springs diverges):
  :math:`u = (M(\theta) + J)(\ddot q_d - K_d(\dot\theta - \dot q_d) - K_p(\theta - q_d)) +
  C(\theta, \dot\theta)\dot\theta + G(\theta)`, with a rigid law's gains a quarter of the
  flatness outer ones, :math:`K_p = (K_1/4)(K_2/4)`, :math:`K_d = (K_1 + K_2)/4`: its bandwidth
  must stay below the springs' first mode (2.3 Hz soft), and with :math:`K_1, K_2` themselves
  (20/s) it diverges on both arms.
- ``composite``: the singular-perturbation composite law (Spong 1987): rigid computed torque on
  the link side plus a fast damping term on the spring's deflection rate,
  :math:`u = u_{rigid}(q, \dot q) + K_v(\dot q - \dot\theta)`,
  :math:`K_v = 2\sqrt{K J}` (the fast mode critically damped with the links held).
- ``flat-ff-pd``: the exact flat feed-forward along the reference with PD on the motor:
  :math:`\theta_d = q_d + K^{-1}\mathrm{RNEA}(q_d, \dot q_d, \ddot q_d)`,
  :math:`u = J\ddot\theta_d + K(\theta_d - q_d) + J(K_3 K_4(\theta_d - \theta) +
  (K_3 + K_4)(\dot\theta_d - \dot\theta))` (the motor's poles at the inner gains).

All three report no virtual control (their metrics for e46 and V are absent). Their ``step``
takes columns (:mod:`flatloops.controllers.vectorised`): Pinocchio and the RNEA jets per copy
(the single run's very calls), the rest elementwise.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flatloops.controllers.base import Controller, ControlOutput
from flatloops.method.columns import matvec, per_copy

FLEX_SYSTEMS = ("flexarm", "flexarm-stiff")


class _ElasticBaseline(Controller):
    systems = FLEX_SYSTEMS

    def __init__(self, setup):
        super().__init__(setup)
        self.model = setup.model
        self.gains = setup.gains
        self._pin = (self.model.pin_model, self.model.pin_model.createData())
        self.k, self.j = self.model.stiffness, self.model.rotor_inertia
        self.k1, self.k2 = self.gains.k1, self.gains.k2

    def _rigid_ctc(self, angle, rate, ref, extra_inertia=0.0):
        r""":math:`(M + J) a + C \dot q + G` [N m] with the rigid law's acceleration a; for
        columns (n, copies) Pinocchio per copy and the rest elementwise (``matvec`` per copy)."""
        k1, k2 = self.k1, self.k2
        a = ref.a - (k1 + k2) * (rate - ref.v) - (k1 * k2) * (angle - ref.p)
        model, data = self._pin
        extra = np.diag(extra_inertia * np.ones(len(angle)))
        if angle.ndim == 2:
            q, dq = np.ascontiguousarray(angle.T), np.ascontiguousarray(rate.T)
            m = np.array([pin.crba(model, data, c).copy() for c in q])  # (copies, n, n)
            m = np.triu(m) + np.swapaxes(np.triu(m, 1), -1, -2)
            bias = np.array([pin.nonLinearEffects(model, data, c, d).copy()
                             for c, d in zip(q, dq, strict=True)])
            return matvec(m + extra, a) + bias.T
        m = pin.crba(model, data, angle)
        m = np.triu(m) + np.triu(m, 1).T
        return (m + extra) @ a + pin.nonLinearEffects(model, data, angle, rate)


class RigidComputedTorque(_ElasticBaseline):
    """Computed torque for a rigid arm, fed back on the motor side (see the module docstring)."""

    name = "rigid-ctc"
    description = "elastic arm: rigid computed torque on the motor side (springs ignored)"

    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    column_constants = ("k1", "k2")
    GAIN_FRACTION = 0.25

    def __init__(self, setup):
        super().__init__(setup)
        fraction = self.GAIN_FRACTION
        self.gains = type(setup.gains)(setup.gains.k1 * fraction, setup.gains.k2 * fraction)
        self.k1, self.k2 = self.gains.k1, self.gains.k2

    def step(self, t, x13, x46, ref):
        n = len(ref.p)
        return ControlOutput(self._rigid_ctc(x13[n:], x46[n:], ref, self.j))


class Composite(_ElasticBaseline):
    """Singular-perturbation composite control (see the module docstring)."""

    name = "composite"
    description = "elastic arm: rigid computed torque on the links plus spring-rate damping (Spong 1987)"

    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    column_constants = ("k1", "k2", "kv")

    def __init__(self, setup):
        super().__init__(setup)
        self.kv = 2.0 * np.sqrt(self.k * self.j)  # [N m s/rad]

    def step(self, t, x13, x46, ref):
        n = len(ref.p)
        return ControlOutput(self._rigid_ctc(x13[:n], x46[:n], ref) + self.kv * (x46[:n] - x46[n:]))


class FlatFeedforwardPD(_ElasticBaseline):
    """The exact flat input along the reference plus motor PD (see the module docstring)."""

    name = "flat-ff-pd"
    description = "elastic arm: exact flat feed-forward along the reference plus PD on the motor"

    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    column_constants = ("k", "j", "kp", "kd")

    def __init__(self, setup):
        super().__init__(setup)
        k3, k4 = (self.gains.more + (self.gains.k2, self.gains.k2))[:2]
        self.kp, self.kd = self.j * k3 * k4, self.j * (k3 + k4)

    def step(self, t, x13, x46, ref):
        n = len(ref.p)
        p, v, a, j, s = ref
        jets = (np.array([p, v, a]), np.array([v, a, j]), np.array([a, j, s]))
        # columns: the jets along each copy's reference, per copy
        tau = per_copy(self.model.jets.torque, *jets) if p.ndim == 2 else self.model.jets.torque(*jets)
        theta_d, dtheta_d, ddtheta_d = p + tau[0] / self.k, v + tau[1] / self.k, a + tau[2] / self.k
        u = (self.j * ddtheta_d + self.k * (theta_d - p) + self.kp * (theta_d - x13[n:])
             + self.kd * (dtheta_d - x46[n:]))
        return ControlOutput(u)
