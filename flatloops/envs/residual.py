r"""The training environment of the ``learned`` controller: an agent's action is the residual.

:class:`ResidualEnv` runs the benchmark's episodes (:class:`~flatloops.envs.tracking.TrackingEnv`'s
case and :class:`~flatloops.runner.sim.Episode`) with the ``learned`` controller itself in the
loop (:class:`~flatloops.controllers.learned.LearnedResidual`), whose policy is the agent: the
observation is the controller's (:func:`~flatloops.controllers.learned.observation`), the action
in :math:`[-1, 1]^n` is held for the controller's ``decision_period``, and the input applied is
flatness's plus ``scale * action``. A policy trained here therefore runs as the controller does
in the benchmark, instant for instant (a test holds the two equal).

Each reset begins the next of its ``cases`` (trajectory, scenario), in turn. Reward: the
benchmark environment's (:meth:`TrackingEnv.reward <flatloops.envs.tracking.TrackingEnv.reward>`,
the squared true tracking error and a small effort term) summed over the held instants, times
``reward_scale``. ``info`` on an episode's last step has the benchmark's ``metrics``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flatloops.controllers.flatness import SuccessiveLoops
from flatloops.controllers.learned import LearnedResidual
from flatloops.envs.tracking import TrackingEnv
from flatloops.errors import InvalidParameter
from flatloops.runner.metrics import compute_metrics
from flatloops.runner.sim import TERMINAL


@dataclass
class AgentPolicy:
    """The controller's policy while training: it returns the agent's last action."""

    scale: np.ndarray
    decision_period: float
    angle_axes: tuple[int, ...]
    memory: float = 0.0
    action: np.ndarray | None = None

    def __call__(self, obs):
        return self.action


class ResidualEnv(gym.Env):
    """Episodes of ``system`` on ``cases`` with the agent's action as the residual input.

    Args:
        system: ``arm`` or ``auv`` (any system ``learned`` supports).
        cases: (trajectory, scenario) pairs, one begun per reset in turn.
        scale: the residual per unit action [N m or N], one per input.
        decision_period: how long each action is held [s].
        angle_axes: the entries of :math:`x_{13}` observed through their sine and cosine.
        seed: the first episode's noise seed, as :class:`TrackingEnv`'s.
        duration: episode length [s] (default: the system's).
        reward_scale: the factor on the summed reward.
        memory: the time constant of the error's leaky integral observed [s] (0: none).
    """

    metadata = {"render_modes": []}

    def __init__(self, system: str, cases: Sequence[tuple[int, str]], scale, decision_period: float,
                 angle_axes: Sequence[int], seed: int = 0, duration: float | None = None,
                 reward_scale: float = 100.0, memory: float = 0.0):
        if not cases:
            raise InvalidParameter("ResidualEnv needs at least one (trajectory, scenario) case")
        self.system, self.cases, self.seed = system, [tuple(c) for c in cases], seed
        self.duration, self.reward_scale = duration, float(reward_scale)
        self.agent = AgentPolicy(np.asarray(scale, dtype=float), float(decision_period), tuple(angle_axes),
                                 float(memory))
        self._envs: dict[tuple, TrackingEnv] = {}
        self._turn = 0
        first = self._env(self.cases[0])
        n = first.system.n
        self.n = n
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        size = 4 * n + 2 * len(self.agent.angle_axes) + (n if memory > 0 else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
        self.tracking: TrackingEnv = first
        self.law: LearnedResidual | None = None

    def _env(self, case) -> TrackingEnv:
        if case not in self._envs:
            trajectory, scenario = case
            self._envs[case] = TrackingEnv(self.system, trajectory, scenario, seed=self.seed,
                                           duration=self.duration)
        return self._envs[case]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.tracking = env = self._env(self.cases[self._turn % len(self.cases)])
        self._turn += 1
        self.episode = env.begin(env.next_noise(seed))
        self.law = LearnedResidual(env.controller_setup(), policy=self.agent)
        return self._observe(), {"case": self.cases[(self._turn - 1) % len(self.cases)]}

    def _observe(self) -> np.ndarray:
        t, x13, x46, ref = self.episode.observe()
        flat = SuccessiveLoops.step(self.law, t, x13, x46, ref)
        return self.law.observe(x13, x46, ref, flat, self.law.memory_next(x13, ref))

    def step(self, action):
        episode, law, env = self.episode, self.law, self.tracking
        self.agent.action = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        total, going = 0.0, True
        for _ in range(law.skip):
            k = episode.k
            t, x13, x46, ref = episode.observe()
            out = law.step(t, x13, x46, ref)
            going = episode.apply(out)
            total += env.reward(episode.e13[k], out.u)
            if not going:
                break
        terminated = episode.status in TERMINAL
        truncated = not going and not terminated
        info = {}
        if going:
            obs = self._observe()
        else:
            obs = np.zeros(self.observation_space.shape, np.float32)
            run = episode.run()
            info["metrics"] = compute_metrics(run, env.system.steady_after).as_dict()
            info["failure"] = str(run.failure) if run.failure else None
        return obs, total * self.reward_scale, terminated, truncated, info

    def close(self):
        """Close the plants of every case begun."""
        for env in self._envs.values():
            env.close()
        self._envs.clear()
        super().close()
