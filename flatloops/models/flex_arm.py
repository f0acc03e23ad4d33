r"""The elastic-joint arm as the controller sees it: Spong's reduced model in four stages, the
links' dynamics from Pinocchio, built from the same MJCF file as the plant.

.. math::

    M(q) \ddot q + C(q, \dot q)\dot q + G(q) = K(\theta - q), \qquad J\ddot\theta + K(\theta - q) = u

In the triangular form of the successive loops (:func:`flatloops.method.loops.successive_loops`),
:math:`x_1 = q`, :math:`x_2 = \dot q`, :math:`x_3 = \theta`, :math:`x_4 = \dot\theta`:

=====  ==========================================  ===================
stage  :math:`f_i`                                 :math:`g_i`
=====  ==========================================  ===================
1      0                                           I
2      :math:`-M^{-1}(Kq + C\dot q + G)`           :math:`M^{-1} K`
3      0                                           I
4      :math:`-J^{-1} K(\theta - q)`               :math:`J^{-1}`
=====  ==========================================  ===================

so :math:`\alpha_1 = r_1`, :math:`\alpha_2 = q + K^{-1}\,\mathrm{RNEA}(q, \dot q, r_2)`,
:math:`\alpha_3 = r_3`, :math:`u = J r_4 + K(\theta - q)`, with :math:`r_i` the rate the stage
must follow. The jets the loops need: the links' :math:`\ddot q` from the model
(``pinocchio.aba``), :math:`\dddot q` from ``computeABADerivatives`` (exact), and the first two
time derivatives of RNEA along the motion from :class:`~flatloops.models.rnea_jets.RneaJets`
(exact). The state is ``x13 = (q, theta)``, ``x46 = (q', theta')``.

Pinocchio's ``buildModelFromMJCF`` keeps only the first top-level body of the file: the links
come first in ``assets/flex_arm.xml``, the world-mounted rotors after, and the model is checked
to hold exactly the link joints, so that this can never silently change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from flatloops.errors import InvalidParameter
from flatloops.method.columns import per_copy
from flatloops.method.kinematics import Identity
from flatloops.models import pinocchio_source
from flatloops.models.rnea_jets import rnea_jets

LINK_JOINTS = ("shoulder", "elbow", "wrist")


class FlexArmModel:
    """Spong's model of the elastic-joint arm in ``mjcf``, with spring stiffness ``stiffness``
    [N m/rad] and rotor inertia ``rotor_inertia`` [kg m^2] (per joint, or one value for all).

    Attributes:
        n: inputs (one per joint), and the dimension of each stage.
        stages: 4.
    """

    stages = 4
    input_method = "four-stage successive loops, RNEA jets"
    #: the hooks also take columns, states (2n, copies): Pinocchio and the jets once per copy,
    #: the rest elementwise (flatloops.method.columns)
    columns = True

    def __init__(self, mjcf: str | Path, stiffness, rotor_inertia):
        self.source = str(mjcf)
        self.pin_model = pinocchio_source.model_from_mjcf(mjcf)  # parsed once per file
        names = tuple(self.pin_model.names[1:])
        if names != LINK_JOINTS:
            raise InvalidParameter(f"the Pinocchio model of {mjcf} has the joints {names}, not the links "
                                   f"{LINK_JOINTS}: the links must be the file's first top-level body")
        self.pin_data = self.pin_model.createData()
        self.n = self.pin_model.nv
        self.stiffness = np.broadcast_to(np.asarray(stiffness, float), (self.n,)).copy()
        self.rotor_inertia = np.broadcast_to(np.asarray(rotor_inertia, float), (self.n,)).copy()
        for name, value in (("stiffness", self.stiffness), ("rotor_inertia", self.rotor_inertia)):
            if not np.all(np.isfinite(value) & (value > 0)):
                raise InvalidParameter(f"{name} must be finite and > 0, got {value.tolist()}")
        self.jets = rnea_jets(self.pin_model)
        self.stage1 = Identity(self.n)

    def same_as(self, other) -> bool:
        return (type(other) is type(self) and other.source == self.source
                and np.array_equal(other.stiffness, self.stiffness)
                and np.array_equal(other.rotor_inertia, self.rotor_inertia))

    def _per_axis(self, values: np.ndarray, like: np.ndarray) -> np.ndarray:
        """Per-axis constants (n,) shaped to multiply ``like``: as they are for vectors, a column
        (n, 1) for columns (n, copies)."""
        return values if like.ndim == 1 else values[:, None]

    def split(self, x13: np.ndarray, x46: np.ndarray):
        """``(q, theta, q', theta')`` of the state."""
        n = self.n
        return x13[:n], x13[n:], x46[:n], x46[n:]

    def link_acceleration(self, q, dq, theta) -> np.ndarray:
        """:math:`\\ddot q = M^{-1}(K(\\theta - q) - C\\dot q - G)` [rad/s^2]."""
        if q.ndim == 2:
            return per_copy(self.link_acceleration, q, dq, theta)
        return pin.aba(self.pin_model, self.pin_data, q, dq, self.stiffness * (theta - q)).copy()

    def last_gain(self, x13, x46):
        """:math:`g_4 = J^{-1}` of :math:`\\ddot\\theta = J^{-1}(u - K(\\theta - q))`."""
        return np.diag(1.0 / self.rotor_inertia)

    def last_state(self, x13, x46):
        """:math:`x_4 = \\dot\\theta`."""
        return x46[self.n:]

    def last_rate(self, x13, x46, u):
        """:math:`\\ddot\\theta = J^{-1}(u - K(\\theta - q))`."""
        q, theta, _, _ = self.split(x13, x46)
        return (u - self._per_axis(self.stiffness, u) * (theta - q)) / self._per_axis(self.rotor_inertia, u)

    def stage_states(self, x13, x46):
        """Jets, rows value first: ``(q, q', q'', q''')``, ``(q', q'', q''')``, ``(theta,
        theta')``, ``(theta',)``; q'' and q''' from the model. The second and fourth are views
        of the first and third."""
        q, theta, dq, dtheta = self.split(x13, x46)
        if x13.ndim == 2:  # columns: the links' jet per copy, the rotors' as they are
            links = per_copy(self._link_jet, q, theta, dq, dtheta)
        else:
            links = self._link_jet(q, theta, dq, dtheta)
        rotors = np.array((theta, dtheta))
        return [links, links[1:], rotors, rotors[1:]]

    def _link_jet(self, q, theta, dq, dtheta) -> np.ndarray:
        """The jet of q (q and its first three derivatives) of one copy."""
        spring = self.stiffness * (theta - q)
        ddq_dq, ddq_dv, minv = pin.computeABADerivatives(self.pin_model, self.pin_data, q, dq, spring)
        ddq = self.pin_data.ddq
        dddq = ddq_dq @ dq + ddq_dv @ ddq + minv @ (self.stiffness * (dtheta - dq))
        return np.array((q, dq, ddq, dddq))

    def stage_inverse(self, stage, x13, x46, rate, states):
        if stage in (1, 3):  # g = I, f = 0
            return rate
        if stage == 2:  # alpha_2 = q + K^-1 RNEA(q, q', r2), with its first two derivatives
            links = states[0][:3]
            if rate.ndim == 3:  # columns: the jets per copy
                torque = per_copy(self.jets.torque, links, states[1], rate)
            else:
                torque = self.jets.torque(links, states[1], rate)
            return links + torque / self._per_axis(self.stiffness, rate[0])
        q, theta, _, _ = self.split(x13, x46)
        inertia, stiffness = self._per_axis(self.rotor_inertia, q), self._per_axis(self.stiffness, q)
        return (inertia * rate[0] + stiffness * (theta - q))[None]

    def coupling_transpose(self, stage, x13, x46, z, states):
        r"""The jet of :math:`g_{stage}^T z`: z itself for stages 1 and 3 (g = I); for stage 2,
        :math:`g_2^T z = K M^{-1} z` and its derivative
        :math:`K(M^{-1}\dot z - M^{-1}\dot M M^{-1} z)`, :math:`\dot M = C + C^T`."""
        if stage != 2:
            return z
        if z.ndim == 3:  # columns: per copy
            return per_copy(lambda a, b, c: self.coupling_transpose(stage, a, b, c, None), x13, x46, z)
        q, _, dq, _ = self.split(x13, x46)
        model, data = self.pin_model, self.pin_data
        minv = pin.computeMinverse(model, data, q).copy()
        out = [self.stiffness * (minv @ z[0])]
        if len(z) > 1:
            c = pin.computeCoriolisMatrix(model, data, q, dq)
            out.append(self.stiffness * (minv @ z[1] - minv @ ((c + c.T) @ (minv @ z[0]))))
        return np.array(out)
