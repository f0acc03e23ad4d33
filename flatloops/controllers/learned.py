r"""``learned``: the successive loops plus a residual input learned by reinforcement learning.

.. math::

    u = u_{\mathrm{flatness}}(x, x^d) + s \odot \pi\big(o(x, x^d)\big),
    \qquad \pi(o) \in [-1, 1]^n

:math:`u_{\mathrm{flatness}}` is the paper's law (:class:`~flatloops.controllers.SuccessiveLoops`,
the nominal model and gains), :math:`\pi` a policy trained with PPO (``python -m bench learn``,
sbx-rl on JAX) and run here in NumPy (:mod:`flatloops.controllers.policy`), :math:`s` the
residual's largest correction per input [N m or N]. The policy decides every
``decision_period`` [s] (0.01 s on the arm, 0.05 s on the AUV; every instant when the control
period is longer) and its action is held in between, as in training.

Why a residual. A policy from scratch has to learn to stabilise a fast, unstable-when-wrong
plant at 1 kHz before it can track; in the budgets measured here (SAC, PPO: 20k to 100k steps)
it did not (the arm spun). A residual starts from flatness (a zero action *is* flatness) and
learns what the nominal model gets wrong on the plant it is trained on: the fair question for a
learned entry is whether it beats the law it corrects, and where it does not.

Observation :math:`o` (float32), for :math:`e_{13} = x_{13} - x_{13}^d` and flatness's virtual
control :math:`x_{46}^*` and its rate:
:math:`[e_{13},\; x_{46} - x_{46}^*,\; x_{46},\; \dot x_{46}^*,\; \sin x_{13,a},\; \cos x_{13,a}]`,
``a`` the angle axes (the arm's three joints; the AUV's heading). Everything a correction of
the model's inertia, Coriolis, damping and gravity terms depends on, in the coordinates of the
loops; no absolute position (the AUV's x, y), so that a trajectory elsewhere is not new.

A policy file may also ask for the leaky integral of :math:`e_{13}` (``memory``, a time constant
[s]), appended to the observation; the committed ones do not (it did worse, docs/learned.md).

The policy per system is ``assets/policies/<system>.npz``; how each was trained (command,
seed, steps, wall time, cases, library versions) is in its ``meta`` and on the documentation's
page of the learned baseline. Batched copy by copy (its step holds a decision counter and an MLP whose
matrix products are not elementwise across copies).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from flatloops.controllers.base import ControlOutput, Setup
from flatloops.controllers.flatness import SuccessiveLoops, _output
from flatloops.controllers.policy import Policy, load_policy
from flatloops.errors import InvalidParameter

#: the systems with a trained policy in ``assets/policies``
SYSTEMS = ("arm", "auv")


def policy_path(system: str) -> Path:
    """Where the committed policy of ``system`` is."""
    from flatloops.parameters.mjcf import assets_dir

    return assets_dir() / "policies" / f"{system}.npz"


@cache
def policy_for(system: str) -> Policy:
    """The committed policy of ``system`` (read once per process)."""
    if system not in SYSTEMS:
        raise InvalidParameter(f"controller 'learned' has a policy for {', '.join(SYSTEMS)}, not {system!r}")
    return load_policy(policy_path(system))


def observation(x13, x46, ref, x46_star, x46_star_dot, angle_axes, memory=None) -> np.ndarray:
    """The policy's observation (see the module docstring), float32; ``memory``: the leaky
    integral of the error, where the policy observes one."""
    angles = x13[list(angle_axes)]
    parts = [x13 - ref.p, x46 - x46_star, x46, x46_star_dot, np.sin(angles), np.cos(angles)]
    if memory is not None:
        parts.append(memory)
    return np.concatenate(parts).astype(np.float32)


class LearnedResidual(SuccessiveLoops):
    """Flatness plus ``scale * policy(observation)`` (see the module docstring).

    Args:
        setup: the run's :class:`~flatloops.controllers.Setup`.
        policy: the policy to run (default: the system's committed one): any callable of the
            observation with the attributes ``scale``, ``decision_period`` and ``angle_axes``
            of a :class:`~flatloops.controllers.policy.Policy` (the training environment gives
            one that returns the agent's action).

    Reports, beside flatness's diagnostics, the residual input as the estimate ``residual``.
    """

    name = "learned"
    description = "flatness plus a residual learned with PPO (sbx-rl), run in NumPy (arm, auv)"
    systems = SYSTEMS
    in_default_suite = False  #: it has its own committed suite, results/suite-learned

    def __init__(self, setup: Setup, policy=None):
        super().__init__(setup)
        self.policy = policy_for(setup.system.name) if policy is None else policy
        n = setup.system.n
        scale = np.asarray(self.policy.scale, dtype=float)
        if scale.shape != (n,):
            raise InvalidParameter(f"the policy's scale has {scale.size} entries, the system {n} inputs")
        self.scale = scale
        self.skip = max(1, round(self.policy.decision_period / setup.system.control_period))
        self.angle_axes = tuple(self.policy.angle_axes)
        self.memory = float(getattr(self.policy, "memory", 0.0))
        self._period = setup.system.control_period
        self._k = 0
        self._z = np.zeros(n) if self.memory > 0 else None
        self._hold(np.zeros(n))

    def _hold(self, action) -> None:
        """Hold ``action`` until the next decision: its residual input and the estimates reported."""
        self._action = np.asarray(action, dtype=float)
        self._residual = residual = self.scale * self._action
        self._estimates = {"residual": residual}

    def memory_next(self, x13, ref):
        """The error's leaky integral with this instant's error, :math:`z_k = z_{k-1} + T (e_k
        - z_{k-1}/\\tau)` (None when the policy observes none)."""
        z = self._z
        return None if z is None else z + self._period * ((x13 - ref.p) - z / self.memory)

    def observe(self, x13, x46, ref, flat, memory=None) -> np.ndarray:
        """The policy's observation at this instant, from flatness's output ``flat``."""
        return observation(x13, x46, ref, flat.x46_star, flat.x46_star_dot, self.angle_axes, memory)

    def step(self, t, x13, x46, ref):
        flat = super().step(t, x13, x46, ref)
        z = None if self._z is None else self._set_memory(x13, ref)
        if self._k % self.skip == 0:
            self._hold(self.policy(self.observe(x13, x46, ref, flat, z)))
        self._k += 1
        u = flat.u + self._residual
        return _output(ControlOutput, (u, flat[1], flat[2], flat[3], self._estimates, None))

    def _set_memory(self, x13, ref):
        self._z = z = self.memory_next(x13, ref)
        return z
