r"""PID with gravity compensation, an outside controller for flatloops.

.. math::

    u = G(q) + R^T M_0 \big(-K_p e - K_d \dot e - K_i \textstyle\int e\, dt\big),
    \qquad e = x_{13} - x_{13}^d, \quad \dot e = R x_{46} - \dot x_{13}^d

Poles: :math:`s^3 + K_d s^2 + K_p s + K_i = (s + k_1)(s + k_2)(s + k_3)` per axis, with
:math:`k_1, k_2` the run's flatness gains and :math:`k_3 = \min k_1 / 5` [1/s]. The integral is
the forward-Euler sum of :math:`e` over the control period, so it holds internal state: flatloops
creates a fresh controller for every run.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flatloops.controllers import Controller, ControlOutput


class PID(Controller):
    """PID on the configuration error with gravity compensation from the nominal model."""

    name = "pid"
    description = "PID with gravity compensation (example package flatloops-pid)"
    #: the two-stage systems whose input is the axes' force: the elastic arms' gravity needs their
    #: input gain, the ROV's eight thrusters an allocation, neither of which this law has
    systems = ("arm", "auv", "ur5", "panda")

    def __init__(self, setup):
        super().__init__(setup)
        k1, k2 = setup.gains.k1, setup.gains.k2
        k3 = np.full_like(k1, k1.min() / 5.0)
        self.kd = k1 + k2 + k3  # [1/s]
        self.kp = k1 * k2 + k1 * k3 + k2 * k3  # [1/s^2]
        self.ki = k1 * k2 * k3  # [1/s^3]
        model = setup.model
        p0 = np.asarray(setup.reference_start.p, float)
        self.m0 = np.linalg.inv(model.input_gain(p0, np.zeros_like(p0)))  # inertia at the start
        self.stage1 = model.stage1
        self.pin = (model.pin_model, model.pin_model.createData()) if hasattr(model, "pin_model") else None
        self.period = setup.system.control_period  # [s]
        self.integral = np.zeros(setup.system.n)  # the integral of e [rad s or m s]

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N m] from Pinocchio (zero for a model without one)."""
        if self.pin is None:
            return np.zeros_like(q)
        return pin.computeGeneralizedGravity(*self.pin, q)

    def step(self, t, x13, x46, ref):
        e = x13 - ref.p
        e_dot = self.stage1.rate(x13, x46) - ref.v
        force = -self.m0 @ (self.kp * e + self.kd * e_dot + self.ki * self.integral)
        self.integral = self.integral + e * self.period
        u, _ = self.stage1.pull_back(x13, x46, force, force)  # R^T F
        return ControlOutput(u + self.gravity(x13))
