"""``python -m bench perf --envs``: environment steps per second of the vector environment.

Measured in one process, alternating, the best of ``repeat``: ``num_envs`` copies of a system's
environment (trajectory 3, nominal, zero actions) stepped by

- :class:`flatloops.envs.vector.TrackingVectorEnv` (the batched path, MuJoCo's C threads),
- Gymnasium's ``SyncVectorEnv`` of the single :class:`~flatloops.envs.tracking.TrackingEnv`
  (one copy at a time through Python), and
- Gymnasium's own ``Reacher-v5`` in a ``SyncVectorEnv`` (the nearest standard MuJoCo arm task;
  it needs ``imageio``, Gymnasium's MuJoCo extra, and is left out without it),

as copy-steps per second, and the ratios; and against the physics floor on the same core:
``mujoco.rollout`` of 64 copies open loop on one thread (the vector environment steps its batch
on one MuJoCo thread by default), its copy-steps per second and the vector environment's cost
per copy-step over it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from bench.floors import system_floor

#: the copies of each measured vector environment
NUM_ENVS = 64
#: steps per timed stretch
STEPS = 500


def _rate(env, actions: np.ndarray, steps: int) -> Callable[[], float]:
    def timed() -> float:
        started = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        return actions.shape[0] * steps / (time.perf_counter() - started)

    return timed


def measure_envs(system: str = "arm", num_envs: int = NUM_ENVS, steps: int = STEPS, repeat: int = 3) -> dict:
    """Copy-steps per second of the vector environment, of ``SyncVectorEnv`` of the single one and
    of ``Reacher-v5`` (None without imageio), best of ``repeat`` alternating stretches."""
    import gymnasium as gym
    from gymnasium.vector import SyncVectorEnv

    from flatloops.envs.tracking import TrackingEnv
    from flatloops.envs.vector import TrackingVectorEnv
    from flatloops.systems import SYSTEMS

    duration = (steps * (repeat + 1) + 2) / 1000.0  # no episode ends inside the timing (1 kHz)
    duration = max(duration, SYSTEMS.get(system).steady_after)
    vector = TrackingVectorEnv(num_envs, system, 3, "nominal", 0, duration)
    sync = SyncVectorEnv([lambda i=i: TrackingEnv(system, 3, "nominal", i, duration)
                          for i in range(num_envs)])
    envs = {"vector": vector, "sync": sync}
    try:
        envs["reacher"] = gym.make_vec("Reacher-v5", num_envs=num_envs, vectorization_mode="sync")
    except (ImportError, gym.error.DependencyNotInstalled):
        pass
    timers = {}
    for name, env in envs.items():
        env.reset(seed=0)
        actions = np.zeros(env.action_space.shape)
        timers[name] = _rate(env, actions, steps)
    best = {name: 0.0 for name in envs}
    for _ in range(repeat):
        for name, timer in timers.items():
            best[name] = max(best[name], timer())
    for env in envs.values():
        env.close()
    best.setdefault("reacher", None)
    best["floor"] = 1.0 / system_floor(system, repeat, steps, threads=1)  # the rollout on one thread
    return best


def print_envs(system: str, repeat: int, num_envs: int = NUM_ENVS, steps: int = STEPS) -> None:
    """The figures of :func:`measure_envs`, one line each (``python -m bench perf --envs``)."""
    rates = measure_envs(system, num_envs, steps, repeat)
    print(f"environments ({system}, {num_envs} copies, trajectory 3, copy-steps per second, "
          f"best of {repeat}):")
    print(f"  {'TrackingVectorEnv (the batched path)':<50} {rates['vector']:10.0f}")
    print(f"  {'SyncVectorEnv of TrackingEnv':<50} {rates['sync']:10.0f}   "
          f"(vector / sync {rates['vector'] / rates['sync']:.2f}x)")
    print(f"  {'physics floor: mujoco.rollout, 1 thread':<50} {rates['floor']:10.0f}   "
          f"(vector's cost per copy-step / floor's {rates['floor'] / rates['vector']:.2f}x)")
    if rates["reacher"] is None:
        print(f"  {'Reacher-v5 (SyncVectorEnv)':<50} {'n/a':>10}   (needs imageio: pip install imageio)")
    else:
        print(f"  {'Reacher-v5 (SyncVectorEnv)':<50} {rates['reacher']:10.0f}   "
              f"(vector / Reacher {rates['vector'] / rates['reacher']:.2f}x)")
