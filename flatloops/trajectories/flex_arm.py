r"""Eight references for the elastic-joint arm, with analytic derivatives up to the fourth.

The flat output of Spong's model is the link angle q; the input needs :math:`q_d^{(4)}`, so
every reference here is a sum of sinusoids or of smooth steps whose first four derivatives are
continuous (the degree-9 step :math:`126\tau^5 - 420\tau^6 + 540\tau^7 - 315\tau^8 + 70\tau^9`,
flat to the fourth derivative at both ends). They are the planar arm's families as far as four
derivatives allow (the chirp and the inverse-kinematics circle are not, and are replaced by a
two-tone sweep and a fast small oscillation that excites the springs). Every run starts
0.02 rad off the reference on each link, the rotors at rest where the springs are relaxed
(:math:`\theta(0) = q(0)`), so that the start needs no large torque.
"""

from __future__ import annotations

import numpy as np

from flatloops.registry import Registry
from flatloops.trajectories.base import Reference4, Trajectory

FLEX_ARM_TRAJECTORIES: Registry[int, type] = Registry("flexarm trajectory")
CENTRE = np.array([0.3, 0.6, 0.4])  # [rad] the arm's pose about which the references move
START_OFFSET = 0.02  # [rad]


class FlexTrajectory(Trajectory):
    """A link reference :math:`q_d(t)` with four derivatives; the state is (q, theta)."""

    start_offset = np.full(3, START_OFFSET)

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x13, x46) = ((q, theta), (q', theta'))`` at t = 0: off the reference, at rest, the
        springs relaxed."""
        q0 = self.sample(np.zeros(1)).p[0] + self.start_offset
        return np.concatenate([q0, q0]), np.zeros(6)


class Sines(FlexTrajectory):
    """:math:`q_d = c + \\sum_k A_k \\sin(\\omega_k t + \\phi_k)` per joint."""

    amplitudes: np.ndarray  # (k, 3) [rad]
    frequencies: np.ndarray  # (k, 3) [Hz]
    phases: np.ndarray  # (k, 3) [rad]

    def sample(self, t: np.ndarray) -> Reference4:
        t = np.asarray(t, float)[:, None, None]
        w = 2 * np.pi * self.frequencies
        arg = w * t + self.phases
        a, s, c = self.amplitudes, np.sin(arg), np.cos(arg)
        return Reference4(CENTRE + (a * s).sum(1), (a * w * c).sum(1), -(a * w**2 * s).sum(1),
                          -(a * w**3 * c).sum(1), (a * w**4 * s).sum(1))


def _sines(amplitudes, frequencies, phases_deg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (np.atleast_2d(amplitudes), np.atleast_2d(frequencies), np.radians(np.atleast_2d(phases_deg)))


def _sines_class(number: int, purpose: str, amplitudes, frequencies, phases=((0.0, 0.0, 0.0),)) -> type:
    a, f, ph = _sines(amplitudes, frequencies, phases)
    return type(f"FlexSines{number}", (Sines,), {"number": number, "purpose": purpose, "amplitudes": a,
                                                 "frequencies": f, "phases": ph})


class Regulation(FlexTrajectory):
    number, purpose = 1, "regulation: hold the pose (0.3, 0.6, 0.4) rad from 0.02 rad off"

    def sample(self, t):
        zeros = np.zeros((len(t), 3))
        return Reference4(np.broadcast_to(CENTRE, (len(t), 3)).copy(), zeros, zeros, zeros, zeros)


def smooth_step(tau: np.ndarray) -> tuple[np.ndarray, ...]:
    """The degree-9 step on [0, 1] (clipped outside) and its first four derivatives in tau."""
    t = np.clip(tau, 0.0, 1.0)
    coef = np.array([0, 0, 0, 0, 0, 126, -420, 540, -315, 70], float)  # increasing powers
    out = []
    for _ in range(5):
        out.append(np.polynomial.polynomial.polyval(t, coef))
        coef = np.polynomial.polynomial.polyder(coef)
    inside = (tau > 0) & (tau < 1)
    return (out[0], *(d * inside for d in out[1:]))


class SmoothSteps(FlexTrajectory):
    """Setpoint changes every 2.5 s, each a degree-9 step of 1.5 s."""

    number = 5
    purpose = "setpoint changes: steps of (0.4, -0.3, 0.3) rad every 2.5 s, each smooth to the 4th derivative"
    steps = np.array([0.4, -0.3, 0.3])
    period, rise = 2.5, 1.5  # [s]

    def sample(self, t):
        t = np.asarray(t, float)
        out = [np.zeros((len(t), 3)) for _ in range(5)]
        out[0] += CENTRE
        for k in range(8):
            tau = (t - (0.5 + k * self.period)) / self.rise
            sign = 1.0 if k % 2 == 0 else -1.0
            for order, value in enumerate(smooth_step(tau)):
                out[order] += sign * np.outer(value / self.rise**order, self.steps)
        return Reference4(*out)


for _cls in (
    Regulation,
    _sines_class(2, "slow sinusoids: 0.2 Hz, amplitudes 0.4/0.3/0.3 rad", (0.4, 0.3, 0.3), (0.2, 0.2, 0.2)),
    _sines_class(3, "fast sinusoids: 1 Hz on every joint, amplitudes 0.2/0.15/0.15 rad, phases 0/90/180 deg",
                 (0.2, 0.15, 0.15), (1.0, 1.0, 1.0), ((0.0, 90.0, 180.0),)),
    _sines_class(4, "per-joint frequencies 0.3/0.5/0.7 Hz, amplitude 0.3 rad", (0.3, 0.3, 0.3),
                 (0.3, 0.5, 0.7)),
    SmoothSteps,
    _sines_class(6, "two-tone sweep: 0.5 Hz and 1.5 Hz together, 0.2 + 0.05 rad",
                 ((0.2, 0.2, 0.2), (0.05, 0.05, 0.05)), ((0.5, 0.5, 0.5), (1.5, 1.5, 1.5))),
    _sines_class(7, "large amplitude: 1 rad at 0.25 Hz on every joint, phases 0/120/240 deg",
                 (1.0, 1.0, 1.0), (0.25, 0.25, 0.25), ((0.0, 120.0, 240.0),)),
    _sines_class(8, "small and fast: 0.03 rad at 2.5 Hz, near the springs' modes", (0.03, 0.03, 0.03),
                 (2.5, 2.5, 2.5)),
):
    FLEX_ARM_TRAJECTORIES.register(_cls.number, _cls)
