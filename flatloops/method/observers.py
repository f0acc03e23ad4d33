r"""The extended-state observer of a last stage: an estimate of the lumped disturbance.

For the last stage of a triangular model, :math:`\dot x_n = f_n(x) + g_n(x)(u + d)`, the
*lumped disturbance* :math:`\sigma = g_n d + (\text{what the model gets wrong})` is taken as an
extra state, constant between updates (Han, "From PID to active disturbance rejection
control", IEEE TIE 56(3), 2009). Per axis, with the model's rate :math:`a = f_n + g_n u`:

.. math::

    \dot{\hat x} = a + \hat\sigma + 2\omega_o (x_n - \hat x), \qquad
    \dot{\hat\sigma} = \omega_o^2 (x_n - \hat x),

whose error dynamics have a double pole at :math:`-\omega_o`: the bandwidth parametrisation of
Gao ("Scaling and bandwidth-parameterization based controller tuning", ACC 2003), one tuning
number :math:`\omega_o` [rad/s]. The tuning rule used here: a few times the last stage's
controller gain (fast enough to follow what the loop must reject, slow enough not to pass the
measurement noise of a difference quotient), and below the Nyquist rate :math:`\pi / T` of the
control period T, beyond which a sampled observer cannot resolve what it estimates.

The observer runs at the control instants on the sampled last stage. Over a period T the input
is held, so with a rate :math:`a_k = f_n + g_n u_k` and a disturbance constant over the period
the stage moves as :math:`x_{k+1} = x_k + T(a_k + \sigma)` (exact for a constant rate); the
observer is that model with an output injection,

.. math::

    \hat x_{k+1} = \hat x_k + T(a_k + \hat\sigma_k) + L_1 (x_k - \hat x_k), \qquad
    \hat\sigma_{k+1} = \hat\sigma_k + L_2 (x_k - \hat x_k),

with both poles of its error at :math:`\beta = e^{-\omega_o T}`, the sampled image of the
double pole :math:`-\omega_o`: :math:`L_1 = 2(1 - \beta)`, :math:`L_2 = (1 - \beta)^2 / T`.
A constant disturbance is then estimated exactly (no discretisation bias), and the observer is
stable for every :math:`\omega_o > 0`.
"""

from __future__ import annotations

import math

import numpy as np

from flatloops.errors import InvalidParameter


def nyquist_rate(period: float) -> float:
    """:math:`\\pi / T` [rad/s]: the highest angular frequency a period ``T`` [s] resolves."""
    return math.pi / period


class ExtendedStateObserver:
    """The observer of the module docstring, for ``n`` axes sharing the bandwidth ``bandwidth``
    [rad/s], stepped every ``period`` [s].

    Attributes:
        x_hat: the estimate of :math:`x_n`.
        sigma_hat: the estimate of the lumped disturbance :math:`\\sigma` [units of
            :math:`\\dot x_n`].
    """

    def __init__(self, n: int, bandwidth: float, period: float):
        if not (math.isfinite(bandwidth) and bandwidth > 0):
            raise InvalidParameter(f"observer bandwidth must be > 0 rad/s, got {bandwidth:g}")
        if bandwidth >= nyquist_rate(period):
            raise InvalidParameter(f"observer bandwidth {bandwidth:g} rad/s is at or above the Nyquist rate "
                                   f"pi/T = {nyquist_rate(period):.4g} rad/s of the control period "
                                   f"T = {period:g} s; it must be below it")
        beta = math.exp(-bandwidth * period)
        self.gain_state, self.gain_disturbance = 2.0 * (1.0 - beta), (1.0 - beta) ** 2 / period
        self.n, self.bandwidth, self.period = n, bandwidth, period
        self.x_hat: np.ndarray | None = None
        self.sigma_hat = np.zeros(n)

    def update(self, x_n: np.ndarray, rate: np.ndarray) -> None:
        """Advance one period from the measured ``x_n`` and the model's rate ``rate`` =
        :math:`f_n + g_n u` of the input held over it."""
        if self.x_hat is None:  # start on the first measurement, with no disturbance
            self.x_hat = np.array(x_n, float)
        innovation = x_n - self.x_hat
        self.x_hat = self.x_hat + self.period * (rate + self.sigma_hat) + self.gain_state * innovation
        self.sigma_hat = self.sigma_hat + self.gain_disturbance * innovation
