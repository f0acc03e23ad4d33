r"""A Kalman filter per axis on a chain of two integrators, over a copies axis, elementwise (the
joint Kalman filter's and the flat Kalman filter's core), and the history that late readings are
compared against.

Each axis has the state :math:`z = (z_1, z_2)` (a position and its rate) with

.. math::

    z_{k+1} = F z_k + G v_k + G w_k, \qquad F = \begin{pmatrix} 1 & T \\ 0 & 1 \end{pmatrix},
    \quad G = \begin{pmatrix} T^2/2 \\ T \end{pmatrix},

:math:`v_k` a known acceleration (0 without a model), :math:`w_k` white with variance
:math:`q` (the discrete white-noise acceleration model, Bar-Shalom, Li and Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, 2001, sec. 6.3.3), so that
:math:`Q = q\,G G^T`. A reading of the position (or of the rate) with variance :math:`r` updates
it with the Kalman gain; the steady-state gains of a position read every instant are Kalata's
closed form of the alpha-beta filter (tested).

A reading that arrives late (its time of validity :math:`t_v` before now) is compared with the
estimate the filter gave at :math:`t_v` (:class:`History`) and the correction is applied now
with the current gain, a rate reading's variance grown by the rate's random walk since: the
innovation is the right one, the gain an approximation that spares replaying the instants since
(the vehicles' EKF does it exactly, by Larsen's method).
"""

from __future__ import annotations

import numpy as np


class History:
    """The estimates of the last ``length`` instants, by instant (a ring), per copy."""

    def __init__(self, length: int, shape: tuple[int, ...]):
        self.length = max(1, int(length))
        self.values = np.zeros((self.length, *shape))
        self._copies = np.arange(shape[0])

    def put(self, k: int, value: np.ndarray) -> None:
        """Keep ``value`` (copies first) as the estimate of instant ``k``."""
        self.values[k % self.length] = value

    def at(self, steps: np.ndarray, k: int, current: np.ndarray) -> np.ndarray:
        """Per copy, the estimate of instant ``steps[i]`` (``current`` where it is ``k``, now)."""
        past = self.values[np.maximum(steps, 0) % self.length, self._copies]
        now = (steps == k).reshape(-1, *([1] * (current.ndim - 1)))
        return np.where(now, current, past)


class AxisKalman:
    """Two-state Kalman filters, one per (copy, axis): arrays of shape (copies, axes)."""

    def __init__(self, position: np.ndarray, rate: np.ndarray, var_position, var_rate, history: int = 1):
        self.z1, self.z2 = position.astype(float).copy(), rate.astype(float).copy()
        shape = self.z1.shape
        self.p11 = np.broadcast_to(np.asarray(var_position, float), shape).copy()
        self.p12 = np.zeros(shape)
        self.p22 = np.broadcast_to(np.asarray(var_rate, float), shape).copy()
        self.history = History(history, (shape[0], 2, shape[1])) if history > 1 else None
        self.gain = (np.zeros(shape), np.zeros(shape))  #: the last position update's gains (k1, k2)
        self.q_step = np.zeros(shape)

    def predict(self, period: float, q, v: np.ndarray | None = None) -> None:
        """One instant ahead: period T [s], acceleration variance ``q`` per axis, known
        acceleration ``v`` (None: 0)."""
        t = period
        if v is None:
            self.z1 = self.z1 + t * self.z2
        else:
            self.z1 = self.z1 + t * self.z2 + (0.5 * t * t) * v
            self.z2 = self.z2 + t * v
        q = np.asarray(q, float)
        self.q_step = q * (t * t)  # the rate's variance added per instant
        p11, p12, p22 = self.p11, self.p12, self.p22
        self.p11 = p11 + 2.0 * t * p12 + t * t * p22 + q * (0.25 * t**4)
        self.p12 = p12 + t * p22 + q * (0.5 * t**3)
        self.p22 = p22 + q * (t * t)

    def keep(self, k: int) -> None:
        """Note the estimate of instant ``k`` (for late readings)."""
        if self.history is not None:
            self.history.put(k, np.stack([self.z1, self.z2], axis=1))

    def reference(self, axes, steps: np.ndarray, k: int, rate: bool) -> np.ndarray:
        """What a reading of ``axes`` valid at instants ``steps`` is compared with: the estimate
        of its time of validity."""
        current = (self.z2 if rate else self.z1)[:, axes]
        if self.history is None or bool((steps == k).all()):
            return current
        past = self.history.at(steps, k, np.stack([self.z1, self.z2], axis=1))
        return past[:, 1 if rate else 0][:, axes]

    def update(self, axes, use: np.ndarray, y: np.ndarray, r, rate: bool = False,
               reference: np.ndarray | None = None, wrap: bool = False,
               late: np.ndarray | None = None) -> None:
        """Update ``axes`` of the copies where ``use`` (copies,) with readings ``y`` (copies,
        len(axes)) of the position (``rate`` False) or of the rate, variance ``r``; ``reference``:
        what ``y`` is compared with (default: the current estimate); ``wrap``: angles, the
        innovation taken in (-pi, pi]; ``late``: instants since each reading's time of validity
        (copies,): a rate reading's variance grows by the rate's random walk since, ``late`` q T^2
        (what it says of now is that much less certain)."""
        axes = np.atleast_1d(axes)
        p11, p12, p22 = self.p11[:, axes], self.p12[:, axes], self.p22[:, axes]
        if late is not None and rate:  # the rate's random walk since its time of validity
            r = r + late[:, None] * self.q_step
        ref = (self.z2 if rate else self.z1)[:, axes] if reference is None else reference
        innovation = np.where(use[:, None], y, ref) - ref
        if wrap:
            innovation = np.remainder(innovation + np.pi, 2 * np.pi) - np.pi
        if rate:
            s = p22 + r
            k1, k2 = p12 / s, p22 / s
            n11, n12, n22 = p11 - k1 * p12, p12 - k1 * p22, (1.0 - k2) * p22
        else:
            s = p11 + r
            k1, k2 = p11 / s, p12 / s
            n11, n12, n22 = (1.0 - k1) * p11, (1.0 - k1) * p12, p22 - k2 * p12
            self.gain[0][:, axes], self.gain[1][:, axes] = k1, k2
        on = np.broadcast_to(use[:, None], innovation.shape)
        self.z1[:, axes] = np.where(on, self.z1[:, axes] + k1 * innovation, self.z1[:, axes])
        self.z2[:, axes] = np.where(on, self.z2[:, axes] + k2 * innovation, self.z2[:, axes])
        self.p11[:, axes] = np.where(on, n11, p11)
        self.p12[:, axes] = np.where(on, n12, p12)
        self.p22[:, axes] = np.where(on, n22, p22)

    def covariance(self) -> np.ndarray:
        """The covariance of (positions, rates) stacked, per copy: (copies, 2 axes, 2 axes)."""
        c, a = self.z1.shape
        out = np.zeros((c, 2 * a, 2 * a))
        i = np.arange(a)
        out[:, i, i], out[:, i, a + i], out[:, a + i, i], out[:, a + i, a + i] = (
            self.p11, self.p12, self.p12, self.p22)
        return out


def history_length(sensors, period: float) -> int:
    """Instants a filter must remember for the latest of ``sensors`` (1: none is late)."""
    longest = max((s.longest_latency for s in sensors), default=0.0)
    return 1 if longest == 0 else int(np.ceil(longest / period)) + 2
