"""Reference trajectories with analytic first and second derivatives.

A trajectory maps an array of times to :class:`Reference` samples
:math:`(x_{13}^d, \\dot x_{13}^d, \\ddot x_{13}^d)`; it is evaluated once for all control
instants before the loop runs, so its cost never lands in the loop.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np


class Reference(NamedTuple):
    """Reference samples, each of shape (N, n): position, velocity, acceleration."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


class Reference4(NamedTuple):
    """Reference samples with derivatives up to the fourth, for chains of four stages (the
    elastic-joint arm's flat output needs its fourth derivative for the input): position,
    velocity, acceleration, jerk, snap, each of shape (N, n)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray


class Trajectory(ABC):
    """A numbered reference with a one-line purpose and an initial state off the reference.

    Attributes:
        number: its number in the system's list (1-8).
        purpose: one line shown by ``python -m bench SYSTEM --list``.
        start_offset: :math:`x_{13}(0) - x_{13}^d(0)`; the run starts at rest,
            :math:`x_{46}(0) = 0`.
    """

    number: int
    purpose: str
    start_offset: np.ndarray

    @abstractmethod
    def sample(self, t: np.ndarray) -> Reference:
        """Reference at times ``t`` [s] (1-D array)."""

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """:math:`(x_{13}(0), x_{46}(0))` of a run: off the reference, at rest."""
        p0 = self.sample(np.zeros(1)).p[0]
        return p0 + self.start_offset, np.zeros_like(p0)


def smootherstep(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic :math:`s = 10\\tau^3 - 15\\tau^4 + 6\\tau^5` on [0, 1] (clipped outside) with
    :math:`ds/d\\tau` and :math:`d^2s/d\\tau^2`; zero slope and curvature at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
    return s, ds, dds
