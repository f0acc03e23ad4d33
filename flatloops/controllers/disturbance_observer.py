r"""``flatness-dob``: the successive loops with a disturbance estimate fed back in the last stage.

An extended-state observer (:class:`flatloops.method.observers.ExtendedStateObserver`, Han 2009 with
Gao's bandwidth tuning) estimates the lumped disturbance :math:`\sigma` of the last stage,
:math:`\dot x_n = f_n + g_n u + \sigma` (an input disturbance d gives :math:`\sigma = g_n d`;
what the model gets wrong is lumped in), from the measured :math:`x_n` and the model's
:math:`f_n + g_n u`. The last stage then asks for :math:`\dot\alpha_{n-1} - K_n z_n -
\hat\sigma`:

.. math::  u = g_n^{-1}\big(\dot\alpha_{n-1} - f_n - K_n z_n - \hat\sigma\big)
           = u_{\text{flatness}} - g_n^{-1}\hat\sigma .

Parameter ``bandwidth`` :math:`\omega_o` [rad/s]: default five times the largest last-stage
gain, at most half the Nyquist rate :math:`\pi/T`; a value at or above :math:`\pi/T` is
refused. The estimate in input units, :math:`\hat d = g_n^{-1}\hat\sigma`, is reported as
``estimates["input_disturbance"]`` (the ``bias`` scenario's truth beside it in the recording),
where the runner keeps estimates (:attr:`~flatloops.controllers.Controller.report_estimates`:
a batch without recordings skips its solve per copy, ~4 us a copy on the arm).
"""

from __future__ import annotations

import numpy as np

from flatloops.controllers.base import ControlOutput, Parameter
from flatloops.controllers.flatness import SuccessiveLoops
from flatloops.method.columns import solve
from flatloops.method.loops import successive_loops
from flatloops.method.observers import ExtendedStateObserver, nyquist_rate


def _default_bandwidth(setup) -> float:
    last = setup.gains.stages[-1]
    return min(5.0 * float(np.max(last)), 0.5 * nyquist_rate(setup.system.control_period))


def _below_nyquist(value: float, setup) -> str | None:
    limit = nyquist_rate(setup.system.control_period)
    if not (np.isfinite(value) and 0 < value < limit):
        return f"> 0 and below the Nyquist rate pi/T = {limit:.4g} rad/s of the control period"
    return None


class DisturbanceObserverLoops(SuccessiveLoops):
    """:class:`~flatloops.controllers.SuccessiveLoops` plus the last stage's extended-state
    observer (module docstring)."""

    name = "flatness-dob"
    columns = True  #: step takes columns (flatloops.controllers.vectorised)
    column_constants = ("observer.gain_state", "observer.gain_disturbance")
    column_state = ("observer.x_hat", "observer.sigma_hat")
    description = "successive loops with an extended-state disturbance observer in the last stage"
    parameters = {**SuccessiveLoops.parameters,
                  "bandwidth": Parameter("rad/s", "observer bandwidth (double pole of its error)",
                                         _default_bandwidth, _below_nyquist)}

    def __init__(self, setup):
        super().__init__(setup)
        self.observer = ExtendedStateObserver(setup.system.n, self.param("bandwidth"),
                                              setup.system.control_period)

    def step(self, t, x13, x46, ref):
        model, observer = self.model, self.observer
        sigma = observer.sigma_hat
        u, virtual, _, v = successive_loops(model, self.stage_gains, x13, x46, ref, disturbance=sigma)
        estimates = None
        if self.report_estimates:  # in input units [N m or N]
            estimates = {"input_disturbance": solve(model.last_gain(x13, x46), sigma)}
        observer.update(model.last_state(x13, x46), model.last_rate(x13, x46, u))
        star = virtual[0]
        return ControlOutput(u, star[0], star[1], v, estimates)
