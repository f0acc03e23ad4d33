r"""``smc``: sliding-mode control on the configuration error, with a boundary layer.

Sliding surface (Slotine and Li, *Applied Nonlinear Control*, 1991, Ch. 7) in configuration
coordinates, :math:`e = x_{13} - x_{13}^d`, :math:`\dot e = R x_{46} - \dot x_{13}^d`:

.. math::

    s = \dot e + \Lambda e, \qquad
    \ddot\eta^* = \ddot x_{13}^d - \Lambda \dot e - K_2 s - \eta\,\mathrm{sat}(s / \phi),

with :math:`\mathrm{sat}` the unit saturation, then the input that gives
:math:`\ddot x_{13} = \ddot\eta^*` through the model, as computed torque does
(:mod:`flatloops.controllers.ctc`). :math:`\Lambda = K_1`; with the exact model,
:math:`\dot s = -K_2 s - \eta\,\mathrm{sat}(s/\phi)`: outside the layer
:math:`|s_i| \le \phi` the switching term pushes with :math:`\eta` against any disturbance
smaller than that (the reaching condition), inside it the law is linear with slope
:math:`K_2 + \eta/\phi`, which is what keeps the input from chattering at the sampling rate.

Parameters: ``boundary_layer`` :math:`\phi` [rad/s or m/s] (default :math:`0.01 K_1`, the
velocity error of a 1 % position error) and ``switching_gain`` :math:`\eta` [rad/s^2 or m/s^2]
(default :math:`\phi \min(10 K_2, 0.2/T)`, so that the slope inside the layer stays well inside
what the control period T can sample). Both must be > 0: a boundary layer of zero is the
discontinuous law, which chatters at the sampling rate, and is refused.
Super-twisting is not built (the boundary layer is the default the issue asks for).

Reports :math:`x_{46}^* = R^T(\dot x_{13}^d - \Lambda e)` (so that :math:`e_{46}` is the
surface in body coordinates) and :math:`V = \tfrac12 |s|^2`.
"""

from __future__ import annotations

import numpy as np

from flatloops.controllers.allocating import ALLOCATION, allocated_model
from flatloops.controllers.base import Controller, ControlOutput, Parameter
from flatloops.method.columns import squared_norm


def _default_layer(setup) -> float:
    return 0.01 * float(np.min(setup.gains.k1))


def _default_switching(setup) -> float:
    slope = min(10.0 * float(np.max(setup.gains.k2)), 0.2 / setup.system.control_period)
    return _default_layer(setup) * slope


class SlidingMode(Controller):
    """Boundary-layer sliding-mode control (module docstring) for the two-stage systems."""

    name = "smc"
    description = "sliding-mode control, s = e' + K1 e, with a boundary layer (no chattering)"
    systems = ("arm", "auv", "ur5", "panda", "rov")
    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    column_constants = ("lam", "k2", "phi", "eta")
    parameters = {
        "boundary_layer": Parameter("rad/s or m/s", "half-width phi of the boundary layer around s = 0",
                                    _default_layer),
        "switching_gain": Parameter("rad/s^2 or m/s^2", "gain eta of the switching term", _default_switching),
        "allocation": ALLOCATION,
    }

    def __init__(self, setup):
        super().__init__(setup)
        self.model = allocated_model(setup.model, self.param("allocation"))
        self.lam, self.k2 = setup.gains.k1, setup.gains.k2
        self.phi, self.eta = self.param("boundary_layer"), self.param("switching_gain")

    def step(self, t, x13, x46, ref):
        fused = getattr(self.model, "fused_law", None) if np.ndim(x13) == 2 else None
        out = None if fused is None else fused("smc", x13, x46, ref, (self.lam, self.k2, self.phi, self.eta))
        if out is not None:  # the whole law in one compiled call, the same bits (the AUV's batches)
            u, x46_star, s = out
            return ControlOutput(u, x46_star, None, 0.5 * squared_norm(s))
        p, v, a = ref
        stage1 = self.model.stage1
        e = x13 - p
        eta_dot = stage1.rate(x13, x46)
        e_dot = eta_dot - v
        s = e_dot + self.lam * e
        eta_ddot = a - self.lam * e_dot - self.k2 * s - self.eta * np.clip(s / self.phi, -1.0, 1.0)
        x46_star, _ = stage1.pull_back(x13, x46, v - self.lam * e, v)
        _, nu_dot = stage1.pull_back(x13, x46, eta_dot, eta_ddot)
        u = self.model.input_for(x13, x46, nu_dot)
        return ControlOutput(u, x46_star, None, 0.5 * squared_norm(s))
