r"""Computed-torque (inverse-dynamics) control in configuration coordinates, PD on the error.

.. math::

    \ddot\eta^* = \ddot x_{13}^d - K_d(\dot\eta - \dot x_{13}^d) - K_p (x_{13} - x_{13}^d),
    \qquad \dot\eta = R\, x_{46}

and the input that gives :math:`\ddot\eta = \ddot\eta^*`:
:math:`\dot x_{46}^* = R^T \ddot\eta^* + \dot{(R^T)} \dot\eta` (the pull-back of stage 1 with
:math:`w = \dot\eta`), :math:`u = g^{-1}(\dot x_{46}^* - f)`. For the arm (R = I) this is
:math:`u = M(\ddot q_d - K_d \dot e - K_p e) + C`; for the AUV the PD acts in the world frame.

Matched gains: :math:`K_p = K_1 K_2`, :math:`K_d = K_1 + K_2` give the poles
:math:`-k_1, -k_2` of the flatness controller (and, for the arm, the same torques).
"""

from __future__ import annotations

import numpy as np

from flatloops.controllers.base import ControlOutput
from flatloops.controllers.flatness import SuccessiveLoops
from flatloops.method.loops import lyapunov, outer_loop


class ComputedTorque(SuccessiveLoops):
    """CTC with :math:`K_p = K_1 K_2`, :math:`K_d = K_1 + K_2` from ``setup.gains``; V and x46*
    are reported with the flatness definitions (same K1) so that runs compare."""

    name = "ctc"
    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    systems = ("arm", "auv", "ur5", "panda", "rov")  # a two-stage law
    description = "computed-torque / inverse-dynamics control, PD on the configuration error"

    def step(self, t, x13, x46, ref):
        k1, k2 = self.gains.k1, self.gains.k2
        fused = getattr(self.model, "fused_law", None) if np.ndim(x13) == 2 else None
        out = None if fused is None else fused("ctc", x13, x46, ref, (k1, k2))
        if out is not None:  # the whole law in one compiled call, the same bits (the AUV's batches)
            u, star, e13, e46 = out
            return ControlOutput(u, star[0], star[1], lyapunov(e13, e46))
        p, v, a = ref
        stage1 = self._stage1
        e13, x46_star, x46_star_dot, e46 = outer_loop(stage1, k1, x13, x46, p, v, a)
        eta_dot = stage1.rate(x13, x46)
        eta_ddot = a - (k1 + k2) * (eta_dot - v) - (k1 * k2) * e13
        _, nu_dot = stage1.pull_back(x13, x46, eta_dot, eta_ddot)
        u = self.model.input_for(x13, x46, nu_dot)
        return ControlOutput(u, x46_star, x46_star_dot, lyapunov(e13, e46))
