"""``python -m bench perf``'s real-loop figures: what the plants of the ``friction`` and
``actuators`` scenarios cost over the nominal plant, per control step at 1 kHz, measured in one
process, alternated (the machine's drift hits all alike), as ratios:

- ``friction``: the physics step with the scenario's friction (MuJoCo's constraint stage for
  dry friction, the C callback for the Panda's sigmoid) over the nominal one, single
  (``mj_step``) and batched (``mujoco.rollout`` of 64 copies on 2 threads, the suite's floor);
- ``actuators``: the actuator stage's cost per step (one copy, and per copy in a stage of 64, as
  a batch runs it) added to the nominal physics step, over that step.

Target: at most 1.15 (15 % more than nominal), batched included.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from bench.floors import RATE, TRAJECTORY, system_floor
from flatloops.scenarios import ACTUATORS, FRICTION
from flatloops.systems import SYSTEMS

STEPS = 2000
COPIES = 64


def _physics_step(name: str, options: dict, repeat: int) -> float:
    """One plant's ``mj_step`` per 1 kHz control step [s], the best of ``repeat``."""
    system = SYSTEMS.get(name)
    with system.plant(**options) as plant:
        substeps = plant.set_timestep_for(1.0 / RATE)
        x13, x46 = system.trajectory(TRAJECTORY, plant).initial_state()
        best = float("inf")
        for _ in range(repeat):
            plant.reset(x13, x46)
            start = time.perf_counter()
            mujoco.mj_step(plant.model, plant.data, STEPS * substeps)
            best = min(best, time.perf_counter() - start)
    return best / STEPS


def _stage_step(model, m: int, copies: int, repeat: int) -> float:
    """The actuator stage per copy and control step [s]."""
    stage = model.stage(copies, m, 1.0 / RATE)
    u = np.random.default_rng(0).normal(size=(copies, m))
    stage(u, slice(None))
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(500):
            stage(u, slice(None))
        best = min(best, time.perf_counter() - start)
    return best / (500 * copies)


def measure(name: str, repeat: int) -> dict[str, float]:
    """The figures of one system (module docstring); nan where a scenario does not apply."""
    out = {}
    friction = FRICTION.get(name)
    single = {"nominal": [], "friction": []}
    batched = {"nominal": [], "friction": []}
    for _ in range(repeat):  # alternated rounds
        for kind in ("nominal", "friction"):
            if kind == "friction" and friction is None:
                continue
            options = {} if kind == "nominal" else {"friction": friction}
            single[kind].append(_physics_step(name, options, 1))
            batched[kind].append(system_floor(name, 1, 500, options=options))
    nominal, nominal_batched = min(single["nominal"]), min(batched["nominal"])
    out["mj_step"], out["rollout"] = nominal, nominal_batched
    out["friction"] = min(single["friction"]) / nominal if friction is not None else float("nan")
    out["friction_batched"] = (min(batched["friction"]) / nominal_batched if friction is not None
                               else float("nan"))
    model = ACTUATORS.get(name)
    if model is None:
        out["stage"] = out["stage_batched"] = out["actuators"] = out["actuators_batched"] = float("nan")
    else:
        with SYSTEMS.get(name).plant() as plant:  # (closed: an open AUV keeps its callback)
            m = plant.model.nu
        out["stage"] = _stage_step(model, m, 1, repeat)
        out["stage_batched"] = _stage_step(model, m, COPIES, repeat)
        out["actuators"] = (nominal + out["stage"]) / nominal
        out["actuators_batched"] = (nominal_batched + out["stage_batched"]) / nominal_batched
    return out


def print_real_loop(systems, repeat: int) -> None:
    print("real loop: each plant's step over the nominal one (1 kHz; target <= 1.15, batched included)")
    for name in systems:
        f = measure(name, max(3, repeat))
        cells = [f"mj_step {f['mj_step'] * 1e6:.1f} us, rollout {f['rollout'] * 1e6:.1f} us/copy"]
        if f["friction"] == f["friction"]:
            cells.append(f"friction {f['friction']:.2f}x (batched {f['friction_batched']:.2f}x)")
        if f["actuators"] == f["actuators"]:
            cells.append(f"actuators: stage {f['stage'] * 1e6:.1f} us -> {f['actuators']:.2f}x (batched: "
                         f"{f['stage_batched'] * 1e6:.2f} us/copy -> {f['actuators_batched']:.2f}x)")
        print(f"  {name}: " + "; ".join(cells), flush=True)
