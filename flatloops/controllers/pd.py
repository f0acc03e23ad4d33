r"""Model-free PD on the configuration error, the industrial default (gravity-free plants).

.. math::

    F = -M_0 \big(K_p e_{13} + K_d (\dot\eta - \dot x_{13}^d)\big), \qquad u = R^T F

with :math:`\dot\eta = R x_{46}` (for the AUV the PD acts in the world frame and the force is
turned into body-frame thrust; for the ROV :math:`R^T` is :math:`J^{-1}` and the thrusts are the
model's allocation of that force). No model is evaluated while running: :math:`M_0` is a constant
tuning matrix, the model's inertia :math:`g^{-1}` at the reference's start, so that with
:math:`K_p = K_1 K_2`, :math:`K_d = K_1 + K_2` the PD has the flatness controller's poles
:math:`-k_1, -k_2` about that configuration at rest. It has no feed-forward and no Coriolis
compensation; that is the point of comparing it.
"""

from __future__ import annotations

import numpy as np

from flatloops.controllers.base import ControlOutput
from flatloops.controllers.flatness import SuccessiveLoops
from flatloops.method.columns import matvec
from flatloops.method.loops import lyapunov, outer_loop


class PD(SuccessiveLoops):
    """PD with the constant inertia ``m0`` (n x n) [kg, kg m^2] of the model at
    ``setup.reference_start``."""

    name = "pd"
    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    column_constants = ("m0",)
    systems = ("arm", "auv", "ur5", "panda", "rov")  # a two-stage law
    description = "model-free PD on the configuration error (constant inertia scaling)"

    def __init__(self, setup):
        super().__init__(setup)
        p0 = np.asarray(setup.reference_start.p, float)
        self.m0 = np.linalg.inv(self.model.input_gain(p0, np.zeros_like(p0)))
        self.m0.setflags(write=False)

    def step(self, t, x13, x46, ref):
        k1, k2 = self.gains.k1, self.gains.k2
        p, v, a = ref
        stage1 = self._stage1
        e13, x46_star, x46_star_dot, e46 = outer_loop(stage1, k1, x13, x46, p, v, a)
        force = matvec(-self.m0, (k1 * k2) * e13 + (k1 + k2) * (stage1.rate(x13, x46) - v))
        tau, _ = stage1.pull_back(x13, x46, force, force)  # R^T F
        u = self.model.allocate(x13, x46, tau)  # the thrusts of tau where thrusters outnumber the axes
        return ControlOutput(u, x46_star, x46_star_dot, lyapunov(e13, e46))
