r"""``adaptive``: Slotine-Li adaptive control of a manipulator, the inertial parameters
estimated online from Pinocchio's joint-torque regressor.

With :math:`\dot q_r = \dot q_d - \Lambda e`, :math:`s = \dot q - \dot q_r = \dot e + \Lambda e`
(Slotine and Li, "On the adaptive control of robot manipulators", IJRR 6(3), 1987):

.. math::

    u = Y(q, \dot q, \dot q_r, \ddot q_r)\,\hat\theta - K_D s, \qquad
    \dot{\hat\theta} = -\Gamma\, Y^T s,

where :math:`Y\theta = M(q)\ddot q_r + C(q, \dot q)\dot q_r + G(q)` with C the Christoffel
form and :math:`\theta` the 10 inertial parameters of every body (Pinocchio's
``toDynamicParameters``: m, m c, the inertia at the joint frame). Pinocchio's
``computeJointTorqueRegressor(q, v, a)`` is the regressor of :math:`M a + C(q,v)v + G`; since
:math:`C(q, v)w` is the symmetric bilinear form whose quadratic form is :math:`C(q,v)v`, the
polarisation identity gives the one Slotine-Li needs exactly, from three calls:

.. math::

    Y = Y_P(q, 0, \ddot q_r) + \tfrac14\big(Y_P(q, \dot q + \dot q_r, 0) - Y_P(q, \dot q - \dot q_r, 0)\big)

(gravity cancels in the difference). With :math:`K_D = K_2 M_0(q)` (:math:`M_0` the nominal
model's inertia) and :math:`V = \tfrac12 s^T M s + \tfrac12 \tilde\theta^T \Gamma^{-1}
\tilde\theta`, :math:`\dot V = -K_2\, s^T M_0 s \le 0` for any parameter error: the tests
check this identity at random states against an independent :math:`\dot M = C + C^T`.

:math:`\Lambda = K_1`; :math:`\Gamma = \gamma I` with parameter ``adaptation_gain``
:math:`\gamma` (default 0.2). The estimate is integrated at the control rate
(:math:`\hat\theta_{k+1} = \hat\theta_k - T\gamma Y^T s`), starting from the nominal model's
parameters, and reported as ``estimates["parameters"]``.

Not for the AUV: its model (Eq. 49-50) is linear in its nine parameters too, so the same law
applies with a hand-written regressor; ``flatness-i`` and ``flatness-dob`` cover its
disturbance and mismatch cases meanwhile.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flatloops.controllers.base import Controller, ControlOutput, Parameter
from flatloops.method.columns import matvec


def dynamic_parameters(model: pin.Model) -> np.ndarray:
    """The 10 inertial parameters of every body of ``model``, stacked (Pinocchio's order)."""
    return np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)])


def slotine_li_regressor(model: pin.Model, data: pin.Data, q, dq, dq_r, ddq_r) -> np.ndarray:
    """:math:`Y` with :math:`Y\\theta = M\\ddot q_r + C(q, \\dot q)\\dot q_r + G` (module
    docstring), shape (nv, 10 nbodies)."""
    zero = np.zeros_like(q)
    y = pin.computeJointTorqueRegressor(model, data, q, zero, ddq_r).copy()
    plus = pin.computeJointTorqueRegressor(model, data, q, dq + dq_r, zero).copy()
    minus = pin.computeJointTorqueRegressor(model, data, q, dq - dq_r, zero)
    return y + 0.25 * (plus - minus)


class SlotineLi(Controller):
    """Slotine-Li adaptive control (module docstring) for the Pinocchio manipulators."""

    name = "adaptive"
    description = "Slotine-Li adaptive control, inertial parameters from Pinocchio's regressor"
    systems = ("arm", "ur5", "panda")
    columns = True  #: step takes columns (flatloops.controllers.vectorised): Pinocchio per copy
    column_constants = ("lam", "k2", "gamma")
    column_state = ("theta",)
    parameters = {"adaptation_gain": Parameter("(as theta) / (N m rad)", "gamma of Gamma = gamma I", 0.2)}

    def __init__(self, setup):
        super().__init__(setup)
        self.model = model = setup.model
        self.pin_model, self.pin_data = model.pin_model, model.pin_model.createData()
        self.theta = dynamic_parameters(self.pin_model)
        self.lam, self.k2 = setup.gains.k1, setup.gains.k2
        self.gamma = self.param("adaptation_gain")
        self.period = setup.system.control_period
        self._lower = np.tril_indices(self.pin_model.nv, -1)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) from Pinocchio's CRBA, whose upper triangle is the one it guarantees: copied onto
        the lower (two index operations; ``triu(m) + triu(m, 1).T`` cost four times as much)."""
        m = pin.crba(self.pin_model, self.pin_data, q).copy()
        lower = self._lower
        m[lower] = m.T[lower]
        return m

    def _columns_regressor(self, q, dq, dq_r, ddq_r):
        """:func:`slotine_li_regressor` and :meth:`mass_matrix` of every copy of columns (n,
        copies): Pinocchio once per copy, written straight into stacks (copies, ...), and the
        elementwise arithmetic around it once for all copies (the same operations per entry as
        one copy's, so the same bits)."""
        qs, dqs, dq_rs, ddq_rs = (np.ascontiguousarray(x.T) for x in (q, dq, dq_r, ddq_r))
        plus_v, minus_v = dqs + dq_rs, dqs - dq_rs
        zero = np.zeros(qs.shape[1])
        model, data = self.pin_model, self.pin_data
        copies, nv, count = len(qs), model.nv, 10 * (model.njoints - 1)
        y0, plus, minus = (np.empty((copies, nv, count)) for _ in range(3))
        m = np.empty((copies, nv, nv))
        regressor, crba = pin.computeJointTorqueRegressor, pin.crba
        for i in range(copies):  # the order of slotine_li_regressor, then mass_matrix
            qi = qs[i]
            y0[i] = regressor(model, data, qi, zero, ddq_rs[i])
            plus[i] = regressor(model, data, qi, plus_v[i], zero)
            minus[i] = regressor(model, data, qi, minus_v[i], zero)
            m[i] = crba(model, data, qi)
        lower_i, lower_j = self._lower
        m[:, lower_i, lower_j] = m[:, lower_j, lower_i]
        return y0 + 0.25 * (plus - minus), m

    def step(self, t, q, dq, ref):
        p, v, a = ref
        e = q - p
        dq_r = v - self.lam * e
        ddq_r = a - self.lam * (dq - v)
        s = dq - dq_r
        theta = self.theta
        if q.ndim == 1:
            y = slotine_li_regressor(self.pin_model, self.pin_data, q, dq, dq_r, ddq_r)
            u = y @ theta - self.k2 * (self.mass_matrix(q) @ s)
            self.theta = theta - (self.period * self.gamma) * (y.T @ s)
        else:  # columns: the regressor and M per copy, the products per copy (flatloops.method.columns)
            y, m = self._columns_regressor(q, dq, dq_r, ddq_r)
            u = matvec(y, theta) - self.k2 * matvec(m, s)
            self.theta = theta - (self.period * self.gamma) * matvec(np.swapaxes(y, 1, 2), s)
        return ControlOutput(u, dq_r, ddq_r, None, {"parameters": theta.copy()})
