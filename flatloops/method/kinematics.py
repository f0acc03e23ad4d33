r"""Stage 1 of the triangular form: :math:`\dot x_{13} = R(x_{13})\, x_{46}`.

The map :math:`R` turns the stage-2 state (velocities) into the rate of the configuration.
Arm: :math:`R = I` (paper Eq. 36). AUV: :math:`R = R_{13}(\psi)`, the planar rotation of
Eq. 50. The successive-loops controller needs, besides :math:`R`, the pull-back of the stage-1
virtual control and its analytic time derivative,

.. math::

    x_{46}^* = R^T w, \qquad
    \dot x_{46}^* = \dot{(R^T)}\, w + R^T \dot w, \qquad
    \dot{(R^T)} = \dot\psi\, \frac{d R^T}{d\psi},

which each map below supplies without finite differences.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from flatloops.method.columns import cos_sin


class Stage1Map(ABC):
    """The map :math:`R(x_{13})` of :math:`\\dot x_{13} = R(x_{13}) x_{46}`."""

    @abstractmethod
    def rate(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        """:math:`\\dot x_{13} = R(x_{13}) x_{46}`."""

    @abstractmethod
    def pull_back(
        self, x13: np.ndarray, x46: np.ndarray, w: np.ndarray, w_dot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:math:`(R^T w,\\; \\dot{(R^T)} w + R^T \\dot w)`, the time derivative taken along
        :math:`\\dot x_{13} = R x_{46}`."""

    def pull_back_jet(self, x13: np.ndarray, x46: np.ndarray, w: np.ndarray) -> np.ndarray:
        """:meth:`pull_back` of the jet ``w`` (rows :math:`w, \\dot w`), as a jet."""
        return np.array(self.pull_back(x13, x46, w[0], w[1]))

    @abstractmethod
    def matrix(self, x13: np.ndarray) -> np.ndarray:
        """:math:`R(x_{13})` as a matrix."""


class Identity(Stage1Map):
    """:math:`R = I`: stage 1 is :math:`\\dot q = \\dot q` (manipulators)."""

    def __init__(self, n: int):
        self.n = n

    def rate(self, x13, x46):
        return x46

    def pull_back(self, x13, x46, w, w_dot):
        return w, w_dot

    def pull_back_jet(self, x13, x46, w):
        return w

    def matrix(self, x13):
        return np.eye(self.n)


class PlanarYaw(Stage1Map):
    """:math:`R_{13}(\\psi)` of paper Eq. 50 for :math:`x_{13} = (x, y, \\psi)`,
    :math:`x_{46} = (u, v, r)` (body-frame surge, sway, yaw rate)."""

    def rate(self, x13, x46):
        c, s = cos_sin(x13[2])
        u, v, r = x46
        return np.array([c * u - s * v, s * u + c * v, r])

    def pull_back(self, x13, x46, w, w_dot):
        c, s = cos_sin(x13[2])
        r = x46[2]
        # R^T w and d/dt(R^T) w = r * dR^T/dpsi w, with dR^T/dpsi = [[-s, c], [-c, -s]] on (x, y).
        x46_star = np.array([c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2]])
        x46_star_dot = np.array(
            [
                c * w_dot[0] + s * w_dot[1] + r * (-s * w[0] + c * w[1]),
                -s * w_dot[0] + c * w_dot[1] + r * (-c * w[0] - s * w[1]),
                w_dot[2],
            ]
        )
        return x46_star, x46_star_dot

    def matrix(self, x13):
        c, s = cos_sin(x13[2])
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
