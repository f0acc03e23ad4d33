r"""``flatness-i``: the successive loops with integral action, as one more stage of the chain.

The integral of the configuration error, :math:`\xi = \int_0^t (x_1 - x_1^d)\,dt`, is a stage
ahead of the triangular chain: :math:`\dot\xi = x_1 - x_1^d`, whose virtual control is
:math:`x_1` itself. The successive loops on the augmented chain :math:`(\xi, x_1, \dots, x_n)`
give, with :math:`z_0 = \xi` and gain :math:`K_0`,

.. math::

    \alpha_0 = x_1^d - K_0 \xi, \qquad
    \alpha_0^{(k)} = x_1^{d\,(k)} - K_0\,(x_1^{(k-1)} - x_1^{d\,(k-1)}) \quad (k \ge 1),

and then stage 1 onwards exactly as :func:`flatloops.method.loops.successive_loops`, with
:math:`\alpha_0` in place of the reference. With the exact model the closed loop is
:math:`\dot z_0 = -K_0 z_0 + z_1`, :math:`\dot z_i = -K_i z_i + g_i z_{i+1}`: triangular, so its
poles are exactly :math:`-K_0, -K_1, \dots, -K_n` (default :math:`K_0 = K_1`; parameter ``k0``
[1/s], one value for every axis). A constant input disturbance moves the equilibrium of
:math:`\xi`, not of :math:`e_1`: the steady-state error it leaves under ``flatness`` goes to zero.

Anti-windup: conditional integration. :math:`\xi` is held on a control step whose input is
at or beyond an actuator limit (``setup.system.u_limits``, the plant's ctrlrange): the
integrator cannot wind up while the actuators cannot act on what it asks for. It integrates
by the rectangle rule, :math:`\xi_{k+1} = \xi_k + T e_{1,k}`, with T the control period.

V reported: :math:`\tfrac12(|\xi|^2 + \sum_i |z_i|^2)`.
"""

from __future__ import annotations

import numpy as np

from flatloops.controllers.base import ControlOutput, Parameter
from flatloops.controllers.flatness import SuccessiveLoops
from flatloops.method.columns import squared_norm
from flatloops.method.loops import successive_loops


class IntegralSuccessiveLoops(SuccessiveLoops):
    """:class:`~flatloops.controllers.SuccessiveLoops` with an integral stage ahead of the chain
    (module docstring). Reports the integral in ``estimates["integral"]``."""

    name = "flatness-i"
    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    column_constants = ("k0", "limits")
    column_state = ("xi",)
    description = "successive loops with an integral stage (poles -K0, -K1, ...; anti-windup)"
    parameters = {**SuccessiveLoops.parameters,
                  "k0": Parameter("1/s", "gain of the integral stage (its pole is -k0)",
                                  lambda setup: float(np.min(setup.gains.k1)))}

    def __init__(self, setup):
        super().__init__(setup)
        self.k0 = self.param("k0")
        self.xi = np.zeros(setup.system.n)
        self.period = setup.system.control_period
        self.limits = np.asarray(setup.system.u_limits, float)

    def step(self, t, x13, x46, ref):
        model, n = self.model, self.model.stages
        states = model.stage_states(x13, x46)
        reference = np.asarray(ref[:])
        error = states[0] - reference[:n]  # e1 and its first n - 1 derivatives
        alpha0 = reference.copy()
        alpha0[0] -= self.k0 * self.xi
        alpha0[1:] -= self.k0 * error
        u, virtual, _, v = successive_loops(model, self.stage_gains, x13, x46, alpha0, states=states)
        xi = self.xi
        lyapunov = v + 0.5 * squared_norm(xi)
        held = np.any(np.abs(u) >= self.limits, axis=0)  # conditional integration (anti-windup)
        if xi.ndim == 1:
            if not held:
                self.xi = xi + self.period * error[0]
        else:  # columns: per copy
            self.xi = np.where(held, xi, xi + self.period * error[0])
        star = virtual[0]
        return ControlOutput(u, star[0], star[1], lyapunov, {"integral": xi.copy()})
