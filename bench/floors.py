"""The physics floor: what ``mujoco.rollout`` needs per copy and control step for a system's
plant with no controller (``python -m bench perf`` and ``perf --envs`` measure against it)."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from flatloops.systems import SYSTEMS

TRAJECTORY = 3  #: the trajectory whose start the floor's plant is reset to
RATE = 1000.0  #: [Hz] the control rate the floor is measured at


def best_of(repeat: int, fn: Callable[[], None]) -> float:
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


ROLLOUT_COPIES, ROLLOUT_THREADS = 64, 2


def rollout_floor(plant, x13, x46, substeps: int, steps: int, repeat: int,
                  threads: int = ROLLOUT_THREADS) -> float:
    """Per copy and control step [s]: ``mujoco.rollout`` stepping ROLLOUT_COPIES copies of the
    plant open loop (zero input) on ``threads`` threads, with its callbacks (the C
    hydrodynamics needs no GIL): the floor a batched runner could reach with no controller."""
    import mujoco
    from mujoco import rollout

    plant.reset(x13, x46)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(plant.model, spec))
    mujoco.mj_getState(plant.model, plant.data, state, spec)
    initial = np.tile(state, (ROLLOUT_COPIES, 1))
    control = np.zeros((ROLLOUT_COPIES, steps * substeps, plant.model.nu))
    datas = [mujoco.MjData(plant.model) for _ in range(threads)]
    seconds = best_of(repeat, lambda: rollout.rollout(plant.model, datas, initial, control))
    return seconds / (ROLLOUT_COPIES * steps)


def system_floor(name: str, repeat: int, steps: int = 2000, threads: int = ROLLOUT_THREADS,
                 options: dict | None = None) -> float:
    """:func:`rollout_floor` of system ``name`` (its plant built with ``options``: a
    scenario's or a sweep point's) at 1 kHz, trajectory 3's start [s per step]."""
    system = SYSTEMS.get(name)
    with system.plant(**(options or {})) as plant:
        x13, x46 = system.trajectory(TRAJECTORY, plant).initial_state()
        return rollout_floor(plant, x13, x46, plant.set_timestep_for(1.0 / RATE), steps, repeat, threads)
