"""A measured sketch for issue 22, item 4 (not yet a baseline): a residual policy on the flatness law,
trained with PPO from sbx-rl (``pip install sbx-rl``: it pulls Stable-Baselines3 and PyTorch with
CUDA, several GB, which is why it is not in any extra yet).

The policy adds ``scale * clip(action, -1, 1)`` [N m] to flatness's input, decides at 100 Hz
(each decision held for 10 control steps), and sees ``[x13 - p, x46 - v, v, a]`` through
VecNormalize; the reward is the environment's, summed over the held steps, times 100. Trained
on the arm's trajectories 1, 2, 4-8 under ``mismatch`` (4-s episodes), checked on trajectory 3.

    python examples/learned/residual_ppo.py 160000

Measured on the 2-core development machine (seed 0): 900 decisions per second; held-out
trajectory 3 under mismatch, rms e13 over t >= 3 s: flatness alone 0.092 rad, the residual after
40,000 decisions (50 s) 0.077 rad, after 160,000 (3 min) 0.036 rad.
"""

import sys
import time

import gymnasium as gym
import numpy as np
from sbx import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from flatloops.controllers import SuccessiveLoops
from flatloops.envs.tracking import TrackingEnv
from flatloops.trajectories.base import Reference

SCALE = [2.0, 1.0, 0.3]  #: the residual's largest correction per joint [N m]
SKIP = 10  #: control steps each decision is held for (100 Hz decisions at 1 kHz)


class Residual(gym.Wrapper):
    """Flatness's input plus ``SCALE * clip(action)``, one decision every ``skip`` steps."""

    def __init__(self, env, scale, skip):
        super().__init__(env)
        self.scale, self.skip = np.asarray(scale, float), skip
        self.n = n = env.unwrapped.system.n
        self.law = SuccessiveLoops(env.unwrapped.controller_setup())
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (4 * n,), np.float32)

    def _obs(self, o):
        n = self.n
        x13, x46, p, v, a = (o[i * n:(i + 1) * n] for i in range(5))
        self._last = (x13, x46, Reference(p, v, a))
        return np.concatenate([x13 - p, x46 - v, v, a]).astype(np.float32)

    def reset(self, **kwargs):
        o, info = self.env.reset(**kwargs)
        self.law = SuccessiveLoops(self.env.unwrapped.controller_setup())
        return self._obs(o), info

    def step(self, action):
        total = 0.0
        for _ in range(self.skip):
            x13, x46, ref = self._last
            u = np.asarray(self.law.step(0.0, x13, x46, ref).u) + self.scale * np.clip(action, -1, 1)
            o, r, term, trunc, info = self.env.step(u)
            total += r
            if term or trunc:
                break
            self._obs(o)
        return self._obs(o), total * 100.0, term, trunc, info


def make(trajectory: int) -> Residual:
    return Residual(TrackingEnv("arm", trajectory, "mismatch", duration=4.0), SCALE, SKIP)


def episode(env: Residual, policy) -> dict:
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(policy(obs))
        done = term or trunc
    return info


def main(steps: int) -> None:
    training = DummyVecEnv([lambda t=t: make(t) for t in (1, 2, 4, 5, 6, 7, 8, 2)])
    envs = VecNormalize(training, norm_reward=True)
    model = PPO("MlpPolicy", envs, seed=0, verbose=0, n_steps=256, batch_size=256)
    started = time.time()
    model.learn(steps)
    wall = time.time() - started
    print(f"residual PPO: {steps} decisions in {wall:.1f} s ({steps / wall:.0f}/s)")
    envs.training = False
    def policy(obs):
        return model.predict(envs.normalize_obs(obs[None])[0], deterministic=True)[0]

    learned = episode(make(3), policy)
    alone = episode(make(3), lambda obs: np.zeros(3))
    print(f"held-out trajectory 3 under mismatch, rms e13: flatness {alone['metrics']['rms_e13']:.3g} rad, "
          f"with the learned residual {learned['metrics']['rms_e13']:.3g} rad")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 160_000)
