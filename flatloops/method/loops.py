r"""Flatness-based control in successive loops (paper Sections 2-4, Eq. 40-41 and 56-57).

Symbols and code names:

=====================  =================  ==============================================
paper                  code               meaning
=====================  =================  ==============================================
:math:`x_{13}`         ``x13``            configuration (arm: q [rad]; AUV: x, y [m], psi [rad])
:math:`x_{46}`         ``x46``            stage-2 state (arm: dq [rad/s]; AUV: u, v [m/s], r [rad/s])
:math:`x_{13}^d`       ``ref.p``          reference configuration, with ``ref.v``, ``ref.a``
:math:`K_1, K_2`       ``gains.k1/k2``    diagonal gains [1/s], every entry > 0
:math:`x_{46}^*`       ``x46_star``       virtual control of stage 1 = setpoint of stage 2
:math:`e_{13}`         ``e13``            :math:`x_{13} - x_{13}^d`
:math:`e_{46}`         ``e46``            :math:`x_{46} - x_{46}^*`
:math:`V`              ``lyapunov``       :math:`\tfrac12 (e_{13}^T e_{13} + e_{46}^T e_{46})` (Eq. 45)
=====================  =================  ==============================================

The law, with :math:`R` the stage-1 map (:math:`I` for the arm):

.. math::

    w &= \dot x_{13}^d - K_1 e_{13}, \qquad x_{46}^* = R^T w \\
    \dot w &= \ddot x_{13}^d - K_1 (R x_{46} - \dot x_{13}^d), \qquad
    \dot x_{46}^* = \dot{(R^T)} w + R^T \dot w \\
    u &= g(x)^{-1} \big(\dot x_{46}^* - f(x) - K_2 e_{46}\big)

The controller that applies this law is :class:`flatloops.controllers.SuccessiveLoops`
(``flatness``); this module holds the method's pieces it and the other laws share.
Every derivative is analytic. In closed loop with the exact model,
:math:`\dot e_{46} = -K_2 e_{46}` and :math:`\dot e_{13} = -K_1 e_{13} + R e_{46}`: the paper's
Eq. 44 drops the coupling :math:`R e_{46}`, so :math:`\dot V < 0` needs
:math:`4 k_{1,i} k_{2,i} > 1` (arm, per joint; :func:`lyapunov_gain_condition`).

For a manipulator (:math:`R = I`, :math:`g = M^{-1}`, :math:`f = -M^{-1}(C + G)`) the law is
:math:`u = M(\ddot q_d - (K_1 + K_2)\dot e - K_1 K_2 e) + C + G`: computed-torque control with
:math:`K_p = K_1 K_2`, :math:`K_d = K_1 + K_2`. The tests check this to round-off.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flatloops.method.columns import squared_norm
from flatloops.method.gains import Gains
from flatloops.method.kinematics import Stage1Map

__all__ = ["LoopsResult", "chain_gain_condition", "lyapunov", "lyapunov_gain_condition",
           "outer_loop", "successive_loops"]


def lyapunov_gain_condition(gains: Gains) -> bool:
    """Whether :math:`4 k_{1,i} k_{2,i} > 1` on every axis, so that :math:`\\dot V < 0` away from
    the origin despite the coupling the paper drops (exact model, continuous time, R = I; for a
    rotation R the sufficient condition is :math:`4 \\min k_1 \\min k_2 > 1`)."""
    return bool(np.all(4.0 * gains.k1 * gains.k2 > 1.0)) and bool(
        4.0 * gains.k1.min() * gains.k2.min() > 1.0
    )


def lyapunov(e13: np.ndarray, e46: np.ndarray) -> float:
    """:math:`V = \\tfrac12 (e_{13}^T e_{13} + e_{46}^T e_{46})` (paper Eq. 45, 60)."""
    if e13.ndim == 1:
        return 0.5 * (float(e13 @ e13) + float(e46 @ e46))
    return 0.5 * (squared_norm(e13) + squared_norm(e46))  # per column (flatloops.method.columns)


def outer_loop(stage1: Stage1Map, k1: np.ndarray, x13, x46, p, v, a):
    """Stage 1 of the successive loops: ``(e13, x46*, x46*', e46)`` for gain ``k1`` [1/s].

    .. math::

        e_{13} = x_{13} - x_{13}^d, \\quad w = \\dot x_{13}^d - K_1 e_{13}, \\quad
        \\dot w = \\ddot x_{13}^d - K_1 (R x_{46} - \\dot x_{13}^d), \\quad
        (x_{46}^*, \\dot x_{46}^*) = \\text{pull-back of } (w, \\dot w), \\quad
        e_{46} = x_{46} - x_{46}^*
    """
    e13 = x13 - p
    w = v - k1 * e13
    w_dot = a - k1 * (stage1.rate(x13, x46) - v)
    x46_star, x46_star_dot = stage1.pull_back(x13, x46, w, w_dot)
    return e13, x46_star, x46_star_dot, x46 - x46_star


class LoopsResult(NamedTuple):
    """One evaluation of the n-stage successive loops.

    Attributes:
        u: the input (the last stage's virtual control).
        virtual: the jets of the virtual controls :math:`\\alpha_1, \\dots, \\alpha_{n-1}` (row k
            the k-th time derivative, as many as the next stages need).
        errors: :math:`z_1, \\dots, z_n`, :math:`z_i = x_i - \\alpha_{i-1}`.
        lyapunov: :math:`V = \\tfrac12 \\sum_i |z_i|^2`.
    """

    u: np.ndarray
    virtual: list[np.ndarray]
    errors: list[np.ndarray]
    lyapunov: float


def successive_loops(model, gains, x13: np.ndarray, x46: np.ndarray, reference,
                     backstepping: bool = False, states=None, disturbance=None) -> LoopsResult:
    r"""The successive loops for a chain of ``model.stages`` stages (paper Section 2).

    With :math:`\alpha_0 = x_1^d` (the reference, ``reference[k]`` its k-th time derivative) and
    :math:`z_i = x_i - \alpha_{i-1}`, stage by stage:

    .. math::

        \alpha_i = g_i^{-1}\big(\dot\alpha_{i-1} - f_i - K_i z_i\big), \qquad u = \alpha_n,

    every :math:`\dot\alpha_{i-1}` analytic: the model's
    :meth:`~flatloops.models.TriangularModel.stage_states` gives the jets of the stage states
    (their derivatives along its own dynamics) and
    :meth:`~flatloops.models.TriangularModel.stage_inverse` the jet of :math:`\alpha_i` from the
    jet of the rate :math:`\dot\alpha_{i-1} - K_i z_i`. For two stages this is Eq. 40-41 / 56-57
    operation for operation.

    A *jet* is an array whose row k is the k-th time derivative; stage i (counted from 0) needs
    ``stages - i`` rows of its state and of :math:`\alpha_{i-1}`. Each stage is three array
    operations on whole jets, the same elementwise arithmetic as row by row.

    With ``backstepping`` the rate of stage i > 1 also has the cross term
    :math:`-g_{i-1}^T z_{i-1}` (the paper's Appendix, Eq. 66, for n stages; its jet from the
    model's :meth:`~flatloops.models.TriangularModel.coupling_transpose`), which makes
    :math:`\dot V = -\sum z_i^T K_i z_i` for any gains.

    Args:
        model: a :class:`~flatloops.models.base.TriangularModel` (or any model with
            ``stages``, ``stage_states`` and ``stage_inverse``).
        gains: :math:`K_1, \dots, K_n` [1/s], one array per stage: shaped (n,), or already
            repeated over the rows of the stage's jet (``stages - i`` rows; cheaper per call).
        x13, x46: the measured configuration and velocity.
        reference: :math:`x_1^d` and its first ``stages`` time derivatives (rows).
        states: the model's :meth:`~flatloops.models.TriangularModel.stage_states` at
            ``(x13, x46)``, if the caller has them.
        disturbance: an estimate :math:`\hat\sigma` of the lumped disturbance in the last
            stage's rate (:math:`\dot x_n = f_n + g_n u + \sigma`), subtracted from the rate
            that stage must follow, so that :math:`u = g_n^{-1}(\dot\alpha_{n-1} - f_n - K_n z_n
            - \hat\sigma)`; None for none.
    """
    n = model.stages
    alpha = np.asarray(reference[:])  # [:] : a plain tuple, which NumPy converts faster
    fused = getattr(model, "fused_loops", None) if n == 2 and x13.ndim == 2 else None
    out = None if fused is None else fused(x13, x46, alpha, gains, backstepping, disturbance)
    if out is not None:  # every stage in one compiled call, the same bits (the AUV's batches)
        u, star, z1, z2 = out
        v = 0.0
        v += squared_norm(z1)
        v += squared_norm(z2)
        return LoopsResult(u, [star], [z1, z2], 0.5 * v)
    if states is None:
        states = model.stage_states(x13, x46)
    errors, virtual = [], []
    v = 0.0
    z = None
    for s in range(n):  # plain loops: this runs at every control step
        rows = n - s
        cross = model.coupling_transpose(s, x13, x46, z[:rows], states) if backstepping and s else None
        z = states[s] - alpha[:rows]
        rate = alpha[1:rows + 1] - gains[s] * z
        if cross is not None:
            rate = rate - cross
        if disturbance is not None and rows == 1:
            rate = rate - disturbance
        error = z[0]
        errors.append(error)
        v += error.dot(error) if error.ndim == 1 else squared_norm(error)  # per column in a batch
        alpha = model.stage_inverse(s + 1, x13, x46, rate, states)
        virtual.append(alpha)
    return LoopsResult(alpha[0], virtual[:-1], errors, float(0.5 * v) if np.ndim(v) == 0 else 0.5 * v)


def chain_gain_condition(gains, couplings) -> bool:
    r"""Whether :math:`V = \tfrac12 \sum |z_i|^2` decreases along the exact closed loop
    :math:`\dot z_i = -K_i z_i + g_i z_{i+1}` (:math:`\dot z_n = -K_n z_n`) for every error.

    :math:`\dot V = z^T A z` with :math:`A` block upper bidiagonal (:math:`-K_i` on the
    diagonal, :math:`g_i` above it); it is negative for all :math:`z \ne 0` iff the symmetric
    part :math:`(A + A^T)/2` is negative definite. Per axis with scalar couplings
    :math:`c_i = |g_i|` this is a tridiagonal test; for two stages and :math:`c_1 = 1` it is
    :math:`4 k_1 k_2 > 1` (:func:`lyapunov_gain_condition`).

    Args:
        gains: per stage, the gains of one axis (scalars) or of all axes (arrays, checked axis
            by axis).
        couplings: :math:`c_1, \dots, c_{n-1}` (same shapes): bounds of the couplings
            :math:`g_i` (for a manipulator's elastic stage, :math:`\|M^{-1} K\|`).
    """
    k = np.atleast_2d(np.array([np.broadcast_to(g, np.shape(gains[0])) for g in gains], float).T)
    c = np.atleast_2d(np.array([np.broadcast_to(g, np.shape(gains[0])) for g in couplings], float).T)
    for k_axis, c_axis in zip(k, c, strict=True):
        a = -np.diag(k_axis) + np.diag(c_axis, 1)
        if not np.all(np.linalg.eigvalsh((a + a.T) / 2) < 0):
            return False
    return True
