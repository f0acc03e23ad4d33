"""``python -m bench perf``: what one control step costs, part by part, in one process.

Figures per control step [us] (1 kHz, so one physics step per control step), each the
fastest of ``--repeat`` timings:

- ``mj_step``: MuJoCo stepping the bare plant (no Python callback);
- ``callback``: what the AUV's hydrodynamics callback adds to one physics step (RK4 calls it
  4 times), the C one where it is built, and the Python reference beside it; 0 for the arm;
- ``model``: the model call the controller makes (arm: Pinocchio RNEA, u = M a + C; AUV: the
  closed form of Eq. 57), and for reference the paper's literal form g^-1 (a - f) with a linear
  solve (arm: computeMinverse + nonLinearEffects + solve);
- ``controller``: the whole law, model call included, and the logic around it, called as the
  runner calls it through the controller interface (``step(t, x13, x46, ref)`` with the
  reference sample built and the output checked);
- ``direct``: the same law called directly (:func:`flatloops.method.loops.successive_loops` with the
  reference rows), without the interface; the ratio ``interface`` = controller / direct is the
  interface's cost (target at most 1.10);
- ``two_stage``: the specialised two-stage law that the generic n-stage one replaced (stage 1,
  stage 2, the model call and a tuple of the results), for what the generality costs;
- ``numpy_jets`` (chains, the elastic arm): the same law with the NumPy RNEA jets, the reference
  implementation of the compiled ones (``flatloops/native/rnea_jets.c``); target for the law
  through the interface on the 3-link elastic arm: at most 40 us;
- ``recording``: writing the .rrd of the run, per step;
- ``loop``: :func:`flatloops.runner.sim.simulate`, everything but recording;
- ratios: loop / (mj_step + model) (target below 4 for the arm) and loop / (mj_step + callback +
  model), the overhead over the plant's own cost; real-time factor of the loop;
- each built-in controller on the system (the robust ones included): its step through the
  interface, and its ratio to ``flatness``;
- ``rollout``: ``mujoco.rollout`` stepping 64 copies open loop on 2 threads, per copy and control
  step: the floor a batched runner could approach (the single-run loop's multiple of it shown);
- ``batched``: the suite's batched path (:func:`flatloops.runner.batch.simulate_batch`), 64 copies of
  the ``flatness`` loop on trajectories 1-8, per copy and control step, on 1 thread (what each
  of the suite's worker processes runs) and on 2 (one process on both cores); beside the
  single-run loop and the floor; and the physics share of it: the same 64 plants in one batch on
  1 thread, stepped with no law, open loop with the inputs the batched run applied (the same
  motion; the rest is the law and the loop, in Python).

The real loop's plants (:mod:`bench.perf_real`): the ``friction`` plant's physics step and the
``actuators`` stage over the nominal step, single and batched, per system.

``--suite`` also runs the default suite (``python -m bench suite``'s matrix, batched, on
``--jobs`` processes) in a process of its own in a temporary folder and prints its wall time,
its runs, control and physics steps, the steps per second, the peak memory of the suite's
process and its workers (sampled every 50 ms from ``/proc``; target under 2 GB), and the
physics floor of the matrix: the time ``mujoco.rollout`` on 2 threads takes for the same
physics steps with no controller, which no runner on this machine can beat, each step on a
plant of the kind its run had (the system and the options its plant was built with: the arm
with a payload body costs up to a tenth more a step than without; the floor on the systems'
nominal plants alone, what earlier versions gave, is printed beside it). A shared machine's
speed drifts by tens of percent within minutes, so the floor is measured at the run's own
moments: right before it, every :data:`SAMPLE_EVERY` seconds during it (the run's processes
stopped with ``SIGSTOP`` meanwhile, a second or so, and that time left out of its wall time) and
right after it; the floor is the mean over the run of these moments (trapezoids over the run's
time; each kind's cost relative to its nominal plant, both measured after the run, is applied
to the nominal plants' costs measured before and during it), and the ratio wall / floor (target
at most 1.5) is printed with the range the slowest and the quickest moment give.
``--suite-args`` replaces the matrix (e.g. ``"--controllers flatness,backstepping,ctc,pd"``).
``--sweep ARGS`` does the same for ``python -m bench sweep ARGS`` (the sweeps' batched path, e.g. a
10,000-run random sweep), its floor from the physics steps of its rows.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bench.floors import RATE, ROLLOUT_COPIES, ROLLOUT_THREADS, TRAJECTORY
from bench.floors import best_of as _best
from bench.floors import rollout_floor as _rollout_floor
from bench.floors import system_floor as _system_floor
from flatloops.controllers import ControlOutput, Setup, SuccessiveLoops, as_output
from flatloops.method.loops import lyapunov, successive_loops
from flatloops.models.base import TriangularModel
from flatloops.models.rnea_jets import RneaJets
from flatloops.plants import callbacks
from flatloops.runner.case import record_case, run_case
from flatloops.runner.sim import check_timing, simulate
from flatloops.systems import SYSTEMS


class _Direct(NamedTuple):  # the result type of the two-stage law before the interface (LoopStep)
    u: np.ndarray
    x46_star: np.ndarray
    x46_star_dot: np.ndarray
    e13: np.ndarray
    e46: np.ndarray
    lyapunov: float


def _best_alternating(repeat: int, *fns: Callable[[], None]) -> list[float]:
    """The fastest of ``repeat`` timings of each of ``fns``, timed in turn [s]."""
    best = [float("inf")] * len(fns)
    for _ in range(repeat):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - start)
    return best


def measure(system_name: str, duration: float, repeat: int) -> dict:
    """Per-step costs [s] of each part for ``system_name`` on trajectory 3 at 1 kHz."""
    system = SYSTEMS.get(system_name)
    model = system.make_model()
    controller = SuccessiveLoops(Setup.for_model(model, system.default_gains()))
    chain = system.stages > 2  # the elastic arm: its model call is the RNEA jets of stage 2
    steps = round(duration * RATE)
    with system.plant() as plant:
        traj = system.trajectory(TRAJECTORY, plant)
        substeps = plant.set_timestep_for(1.0 / RATE)
        ref_t = np.arange(steps) / RATE
        ref = traj.sample(ref_t)
        x13, x46 = traj.initial_state()
        states = [(x13 + 0.01 * np.sin(k), x46 + 0.1 * np.cos(k)) for k in range(steps)]

        def physics(p):
            def run():
                p.reset(x13, x46)
                for _ in range(steps):
                    p.step(substeps)
            return run

        def model_call():
            for k in range(steps):
                if chain:
                    jets = model.stage_states(*states[k])
                    model.stage_inverse(2, *states[k], jets[1], jets)
                else:
                    model.input_for(states[k][0], states[k][1], ref.a[k])

        def literal_model_call():
            for k in range(steps):
                TriangularModel.input_for(model, states[k][0], states[k][1], ref.a[k])

        n = len(system.u_labels)  # the inputs (the ROV: 8 thrusters for 6 axes)

        def control():  # what Episode does around the call
            step = controller.step
            for k in range(steps):
                sample = tuple.__new__(type(ref), tuple(f[k] for f in ref))
                out = step(ref_t[k], states[k][0], states[k][1], sample)
                if type(out) is not ControlOutput:
                    out = as_output(out)
                if out.u.shape != (n,):
                    raise AssertionError

        gains = controller.stage_gains

        def direct():  # the same law without the interface: successive_loops(x13, x46, (p, v, a))
            for k in range(steps):
                x13, x46 = states[k]
                successive_loops(model, gains, x13, x46, tuple(f[k] for f in ref))

        numpy_model = None
        if chain:  # the same model with the NumPy reference jets
            numpy_model = system.make_model()
            numpy_model.jets = RneaJets(numpy_model.pin_model)

        numpy_steps = min(steps, 1000)  # the slow reference: a second of control steps is enough

        def numpy_jets():
            for k in range(numpy_steps):
                x13, x46 = states[k]
                successive_loops(numpy_model, gains, x13, x46, tuple(f[k] for f in ref))

        def two_stage():  # the specialised two-stage law the generic n-stage one replaced
            law = controller
            for k in range(steps):
                x13, x46 = states[k]
                e13, x46_star, x46_star_dot, e46 = law.outer_loop(x13, x46, ref.p[k], ref.v[k], ref.a[k])
                u = law.model.input_for(x13, x46, law.stage2_rate(x13, x46, e13, x46_star_dot, e46))
                _Direct(u, x46_star, x46_star_dot, e13, e46, lyapunov(e13, e46))

        with plant.without_callbacks() as bare, callbacks.suspended():
            f = {"mj_step": _best(repeat, physics(bare)) / steps}  # no Python in the step at all
        has_callbacks = bare is not plant
        f["callback"] = _best(repeat, physics(plant)) / steps - f["mj_step"] if has_callbacks else 0.0
        f["callback_python"] = float("nan")
        if has_callbacks and getattr(plant, "native", False):  # the Python reference, for comparison
            from flatloops.plants.native_hydrodynamics import python_reference

            with python_reference(), system.plant() as reference:
                reference.set_timestep_for(1.0 / RATE)
                f["callback_python"] = _best(repeat, physics(reference)) / steps - f["mj_step"]
        f["model"] = _best(repeat, model_call) / steps
        f["model_literal"] = float("nan") if chain else _best(repeat, literal_model_call) / steps
        # alternated, so that both see the same machine: the ratio is what counts
        timed = _best_alternating(max(repeat, 5), control, direct, numpy_jets if chain else two_stage)
        f["controller"], f["direct"] = timed[0] / steps, timed[1] / steps
        f["two_stage"] = float("nan") if chain else timed[2] / steps
        f["numpy_jets"] = timed[2] / numpy_steps if chain else float("nan")
        f["interface"] = f["controller"] / f["direct"]
        f["controller_logic"] = f["controller"] - f["model"]
        f["loop"] = _best(repeat, lambda: simulate(plant, controller, traj, duration, RATE)) / steps
        f["controllers"] = _registry_costs(system, states, ref, ref_t, repeat)
        f["rollout"] = _rollout_floor(plant, x13, x46, substeps, min(steps, 2000), repeat)
    f["batched"] = _batched(system, min(steps, 2000) / RATE, 1, repeat)
    f["batched_physics"] = _batched_physics(system, min(steps, 2000) / RATE, repeat)
    f["batched_2"] = _batched(system, min(steps, 2000) / RATE, 2, repeat)
    result = run_case(system, TRAJECTORY, duration, RATE)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "perf.rrd"
        f["recording"] = _best(repeat, lambda: record_case(result, path)) / steps
    f["ratio"] = f["loop"] / (f["mj_step"] + f["model"])
    f["ratio_plant"] = f["loop"] / (f["mj_step"] + f["callback"] + f["model"])
    f["real_time_factor"] = 1.0 / (RATE * f["loop"])
    f["model_method"] = model.input_method
    return f


BATCH_COPIES = 64


def _batch_cases(system, duration: float):
    """BATCH_COPIES ``flatness`` cases (nominal, trajectories 1-8 in turn), started."""
    from flatloops.runner.case import start_case

    return [start_case(system, 1 + i % 8, duration) for i in range(BATCH_COPIES)]


def _run_batch(started, threads: int):
    from flatloops.runner.batch import simulate_batch

    cases = [s.case for s in started]
    try:
        return simulate_batch([c.plant for c in cases], [s.law for s in started],
                              [c.reference for c in cases], cases[0].t, cases[0].rate,
                              [c.trajectory.initial_state() for c in cases], nthread=threads)
    finally:
        for c in cases:
            c.plant.close()


def _batched(system, duration: float, threads: int, repeat: int) -> float:
    """Per copy and control step [s]: :func:`~flatloops.runner.batch.simulate_batch` of BATCH_COPIES
    ``flatness`` copies (nominal, trajectories 1-8 in turn) on ``threads`` MuJoCo threads."""
    def once() -> float:
        started = _batch_cases(system, duration)
        begun = time.perf_counter()
        _run_batch(started, threads)
        return (time.perf_counter() - begun) / (BATCH_COPIES * (len(started[0].case.t)))

    return min(once() for _ in range(repeat))


def _batched_physics(system, duration: float, repeat: int) -> float:
    """Per copy and control step [s]: the physics share of :func:`_batched` on 1 thread: the same
    plants in one batch (on shared models, as the batched path), started where the
    batched run started and stepped open loop with the inputs it applied, so that MuJoCo follows
    the very same motion (a plant left to itself can fall into its joint limits, whose
    constraints cost more than the motion the suite measures)."""
    import mujoco.batch

    from flatloops.runner.batch import PERSISTENT, STATE_FIELDS
    from flatloops.runner.batch_models import batch_models

    runs = _run_batch(_batch_cases(system, duration), 1)
    inputs = np.stack([r.u for r in runs], axis=1)  # (steps + 1, copies, n)
    started = _batch_cases(system, duration)
    plants = [s.case.plant for s in started]
    try:
        substeps = {p.set_timestep_for(1.0 / RATE) for p in plants}.pop()
        for s in started:
            s.case.plant.reset(*s.case.trajectory.initial_state())
        models = batch_models([p.model for p in plants])
        batch = mujoco.batch.Batch(models.base, BATCH_COPIES, nthread=1, persistent=PERSISTENT)
        models.load(batch)
        views = {f: batch.bind(f) for f in STATE_FIELDS}
        initial = {f: np.array([getattr(p.data, f) for p in plants]) for f in STATE_FIELDS}
        ctrl, act = batch.bind("ctrl"), plants[0].actuator_index
        steps = len(inputs) - 1

        def run():
            for f in STATE_FIELDS:
                views[f][:] = initial[f]
            batch.forward()
            for k in range(steps):
                ctrl[:, act] = inputs[k]
                batch.step(nstep=substeps)
        return _best(repeat, run) / (BATCH_COPIES * steps)
    finally:
        for p in plants:
            p.close()


#: seconds of a run between two samples of its floor (``measure_suite``'s ``sample``)
SAMPLE_EVERY = 20.0


def measure_suite(jobs: int, extra: list[str], command_name: str = "suite",
                  sample: Callable[[], dict] | None = None, every: float = SAMPLE_EVERY) -> dict:
    """Run the default suite (or ``extra``'s matrix; with ``command_name`` "sweep", the sweep of
    ``extra``) batched on ``jobs`` processes, as a user would (``python -m bench suite`` in a
    process of its own), in a temporary folder: wall time [s], runs, control and physics steps,
    peak memory of that process and its workers [B]. With ``sample``, every ``every`` seconds of
    the run its processes are stopped (``SIGSTOP``, where the platform has it), ``sample()`` is
    called and they go on: ``floor_samples`` lists ``(seconds of the run so far, what it
    returned)``, and the wall time leaves out the stops (``paused`` [s])."""
    import json
    import signal
    import subprocess

    can_stop = sample is not None and hasattr(signal, "SIGSTOP")
    samples: list[tuple[float, dict]] = []
    paused = 0.0
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / command_name
        command = [sys.executable, "-m", "bench", command_name, "--out", str(out), "--jobs", str(jobs),
                   *extra]
        peak = 0
        with open(Path(folder) / "stderr", "w+") as errors:
            begun = time.perf_counter()
            # a session of its own: one signal stops (and continues) the run and all its workers
            proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=errors,
                                    start_new_session=can_stop)
            memory = _TreeMemory(proc.pid)
            due = every
            try:
                while proc.poll() is None:
                    peak = max(peak, memory.sample())
                    time.sleep(0.05)
                    ran = time.perf_counter() - begun - paused
                    if can_stop and ran >= due and proc.poll() is None:
                        stopped = time.perf_counter()
                        os.killpg(proc.pid, signal.SIGSTOP)
                        try:
                            samples.append((ran, sample()))
                        finally:
                            os.killpg(proc.pid, signal.SIGCONT)
                        paused += time.perf_counter() - stopped
                        due = ran + every
            except BaseException:  # Ctrl-C reaches only this session: end the run's too
                if can_stop and proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGCONT)
                    os.killpg(proc.pid, signal.SIGINT)
                proc.wait()
                raise
            wall = time.perf_counter() - begun - paused
            errors.seek(0)
            lines = errors.read().strip().splitlines()
        if proc.returncode != 0:
            raise SystemExit(f"the suite failed (exit {proc.returncode}): {lines[-1] if lines else ''}")
        rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    control = physics = 0
    by_system: dict[str, int] = {}
    by_plant: dict[tuple, int] = {}  # (system, the names of its plant's options): physics steps
    options: dict[tuple, dict] = {}  # the options of the first row of each
    from flatloops.runner.sim import DEFAULT_RATE
    from flatloops.runner.sweeps import conditions_of
    from flatloops.scenarios import compose

    for row in rows:
        duration = (row["metrics"] or {}).get("duration") or 0.0
        conditions = (conditions_of(row["system"], row["point"]) if "point" in row
                      else compose(tuple(row["scenario"].split("+")), row["system"]))
        rate = conditions.rate or DEFAULT_RATE
        control += round(duration * rate) + 1
        steps = round(duration * 1000.0)  # 1 ms physics steps
        physics += steps
        by_system[row["system"]] = by_system.get(row["system"], 0) + steps
        plant = (row["system"], _kind(conditions.plant_options))
        by_plant[plant] = by_plant.get(plant, 0) + steps
        options.setdefault(plant, dict(conditions.plant_options))
    return {"wall": wall, "runs": len(rows), "control_steps": control, "physics_steps": physics,
            "physics_steps_by_system": by_system, "physics_steps_by_plant": by_plant,
            "plant_options": options, "peak_memory": peak, "floor_samples": samples, "paused": paused}


def physics_floor(steps_by_system: dict[str, int], floors: dict[str, float], repeat: int) -> float:
    """Wall time [s] ``mujoco.rollout`` needs for these physics steps per system with no
    controller (each system's :func:`_rollout_floor` per 1-ms step, measured where ``floors``
    lacks it): no batched runner on this machine can run the matrix faster."""
    total = 0.0
    for name, steps in steps_by_system.items():
        if name not in floors:
            floors[name] = _system_floor(name, repeat)
        total += steps * floors[name]
    return total


def _kind(options: dict) -> tuple:
    """What tells plants' physics apart by cost: the names of the options they were built with,
    a number's whether it is 0 (a payload of 0 kg adds no body), never the values themselves."""
    return tuple((name, bool(value)) if isinstance(value, (int, float)) else name
                 for name, value in sorted(options.items()))


def own_plants_floor(steps_by_plant: dict[tuple, int], options: dict[tuple, dict],
                     moments: list[dict[str, float]], repeat: int) -> tuple[list[float], float]:
    """The floor of a run's physics steps on its own plants [s], ``(at each of moments,
    after)``: each kind of plant (a system and :func:`_kind` of the options its runs' plants
    were built with: the arm's payload body costs up to a tenth more a step) at its
    :func:`_rollout_floor` cost, measured now, right after the run (the best of ``2 repeat + 1``
    rounds, each round every plant once, 1000 steps); and the same at each earlier moment (before
    the run, during it): each kind's cost relative to its system's nominal plant (measured in the
    same rounds) times that plant's cost in the moment's dict (measured then, when the kinds
    were not known yet)."""
    systems = sorted({system for system, _ in steps_by_plant})
    kinds = [(system, names) for system, names in steps_by_plant if names]
    runs: dict = {}
    for _ in range(2 * repeat + 1):  # rounds of every plant once: the machine's drift hits all alike
        for system in systems:
            runs.setdefault((system, ()), []).append(_system_floor(system, 1, 1000))
        for kind in kinds:
            runs.setdefault(kind, []).append(_system_floor(kind[0], 1, 1000, options=options[kind]))
    cost = {kind: min(values) for kind, values in runs.items()}
    earlier = [0.0] * len(moments)
    after = 0.0
    for (system, names), steps in steps_by_plant.items():
        after += steps * cost[(system, names)]
        for i, nominal in enumerate(moments):
            earlier[i] += steps * nominal[system] * cost[(system, names)] / cost[(system, ())]
    return earlier, after


def run_mean(times: list[float], values: list[float]) -> float:
    """The mean over a run of a quantity sampled at ``times`` [s] (its start first, its end
    last), linear between samples (trapezoids)."""
    if len(times) != len(values) or len(times) < 2 or times[-1] <= times[0]:
        raise ValueError(f"need two or more samples over a run of positive length, got times {times}")
    area = sum((times[i + 1] - times[i]) * (values[i] + values[i + 1]) / 2 for i in range(len(times) - 1))
    return area / (times[-1] - times[0])


class _TreeMemory:
    """Resident memory [B] of a process and all its descendants (Linux /proc; 0 elsewhere),
    sampled often: the descendants are found from the parent of every process on the machine
    (about 2 ms, which every 50 ms took 4 % of a core from the run being measured), so once per
    ``rescan`` seconds; each sample reads the memory of the processes found (about 0.1 ms)."""

    def __init__(self, root: int, rescan: float = 1.0):
        self.root, self.rescan = root, rescan
        self._pids: list[int] = []
        self._found = -float("inf")

    def sample(self) -> int:
        import os

        now = time.monotonic()
        if now - self._found >= self.rescan:
            self._pids, self._found = _descendants(self.root), now
        total = 0
        for pid in self._pids:
            try:
                with open(f"/proc/{pid}/statm") as f:
                    total += int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
            except OSError:
                continue  # it ended meanwhile
        return total


def _descendants(root: int) -> list[int]:
    """``root`` and every process below it (Linux /proc; [root] elsewhere)."""
    import os

    children: dict[int, list[int]] = {}
    try:
        entries = os.listdir("/proc")
    except OSError:
        return [root]
    for entry in entries:
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
            children.setdefault(ppid, []).append(int(entry))
    found, todo = [], [root]
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo += children.get(pid, [])
    return found


def _registry_costs(system, states, ref, ref_t, repeat: int) -> dict[str, float]:
    """Each built-in controller that supports ``system``: its step through the interface [s],
    timed in alternation over the same states (a second of control steps at most), each built
    as a run of trajectory 3 builds it (its reference: a planner's horizon follows the run's, not
    a reference at rest at zero, from which the AUV's NMPC solve fails at once and costs nothing
    like a real step)."""
    from flatloops.controllers import CONTROLLERS, resolve
    from flatloops.runner.case import prepare_case

    steps = min(len(states), 1000)
    names = [name for name in CONTROLLERS.keys() if resolve(name).supports(system.name)]
    case = prepare_case(system, TRAJECTORY, max(len(states) / RATE, 1.0), RATE)
    case.plant.close()

    def timed(name):
        law = resolve(name).build(case.setup(system.default_gains()))

        def run():
            for k in range(steps):
                sample = tuple.__new__(type(ref), tuple(f[k] for f in ref))
                law.step(ref_t[k], states[k][0], states[k][1], sample)
        return run

    best = _best_alternating(max(repeat, 3), *(timed(name) for name in names))
    return {name: seconds / steps for name, seconds in zip(names, best, strict=True)}


def main(args: argparse.Namespace, systems_of: Callable[[str, list[str]], list[str]] | None = None) -> int:
    """``python -m bench perf``; ``systems_of(command, options)``: the systems a suite or sweep
    command line runs (the command line's parser knows them), for its floor (none: sampled on
    the run's own plants only)."""
    check_timing(args.duration, RATE)  # at least one control step, within the memory budget
    print(f"cost per control step (1 kHz, trajectory {TRAJECTORY}, {args.duration:g} s simulated, "
          f"best of {args.repeat}) [us]")
    floors: dict[str, float] = {}  # rollout per physics step [s] (at 1 kHz one a control step)
    systems = list(args.systems)
    for i, name in enumerate(systems):
        print(f"[perf: measuring {name}, {i + 1} of {len(systems)}]", file=sys.stderr, flush=True)
        f = measure(name, args.duration, args.repeat)
        floors[name] = f["rollout"]
        model = f.pop("model_method")
        print(f"{name}:")
        rows = [
            ("mj_step (bare physics, RK4)", f["mj_step"]),
            ("hydrodynamics callback (per physics step)", f["callback"]),
            ("  the same in Python (the reference)", f["callback_python"]),
            (f"model call ({model})", f["model"]),
            ("model, paper's literal g^-1 (a - f) with solve", f["model_literal"]),
            ("controller through the interface (law incl. model)", f["controller"]),
            ("the same law with the NumPy RNEA jets", f["numpy_jets"]),
            ("the same law called directly (no interface)", f["direct"]),
            ("two-stage law before the n-stage engine", f["two_stage"]),
            ("controller logic (law minus model call)", f["controller_logic"]),
            ("recording (.rrd, per step)", f["recording"]),
            ("whole loop (simulate)", f["loop"]),
        ]
        chain = f["numpy_jets"] == f["numpy_jets"]
        for label, seconds in rows:
            if seconds != seconds:  # nan: does not apply to this system
                continue
            note = "   (target <= 40)" if chain and label.startswith("controller through") else ""
            print(f"  {label:<50} {seconds * 1e6:8.2f}{note}")
        if chain:
            print(f"  {'compiled jets: NumPy law / compiled law':<50} "
                  f"{f['numpy_jets'] / f['direct']:8.2f}")
        print(f"  {'interface cost: controller / direct call':<50} {f['interface']:8.2f}   (target <= 1.10)")
        print(f"  {'loop / (mj_step + model call)':<50} {f['ratio']:8.2f}"
              + ("   (target < 4)" if name == "arm" else ""))
        print(f"  {'loop / (mj_step + callback + model call)':<50} {f['ratio_plant']:8.2f}")
        print(f"  {'real-time factor of the loop':<50} {f['real_time_factor']:8.1f}x")
        label = f"mujoco.rollout floor ({ROLLOUT_COPIES} copies, {ROLLOUT_THREADS} threads)"
        print(f"  {label:<50} {f['rollout'] * 1e6:8.2f}   (per copy-step; loop / floor "
              f"{f['loop'] / f['rollout']:.1f}x)")
        for key, threads in (("batched", 1), ("batched_2", 2)):
            label = f"batched path ({BATCH_COPIES} copies, {threads} thread{'s' if threads > 1 else ''})"
            print(f"  {label:<50} {f[key] * 1e6:8.2f}   (per copy-step; loop / batched "
                  f"{f['loop'] / f[key]:.1f}x, batched / floor {f[key] / f['rollout']:.2f}x)")
            if threads == 1:
                print(f"  {'  of which physics (the batch stepped, no law)':<50} "
                      f"{f['batched_physics'] * 1e6:8.2f}   (the law and the loop: "
                      f"{(f['batched'] - f['batched_physics']) * 1e6:.2f})")
        costs = f["controllers"]
        print("  each built-in controller's step [us] (and / flatness):")
        for label, seconds in costs.items():
            print(f"    {label:<48} {seconds * 1e6:8.2f}   ({seconds / costs['flatness']:.2f}x)")
        sys.stdout.flush()
    from bench.perf_real import print_real_loop

    print_real_loop(systems, args.repeat)
    from bench.perf_sensing import print_sensing

    print_sensing(systems, args.repeat)
    if getattr(args, "ways", False):
        from bench.perf_ways import print_ways

        print_ways(args.duration, args.repeat)
    if args.envs:
        from bench.perf_envs import print_envs

        print_envs(list(args.systems)[0], args.repeat)
    import shlex

    studies = []
    if args.suite:
        extra = shlex.split(args.suite_args or "")
        studies.append(("suite", extra, f"suite ({' '.join(extra) or 'the default matrix'}, batched, "
                                        f"{args.jobs} processes):"))
    if args.sweep:
        studies.append(("sweep", shlex.split(args.sweep),
                        f"sweep ({args.sweep}, batched, {args.jobs} processes):"))
    for command_name, extra, title in studies:
        print(title, flush=True)
        systems = systems_of(command_name, extra) if systems_of is not None else []
        floors = {name: _system_floor(name, args.repeat) for name in systems}

        def moment(systems=systems) -> dict[str, float]:  # the nominal plants' cost now, the run stopped
            return {name: _system_floor(name, 2, 1000) for name in systems}  # best of two
        s = measure_suite(args.jobs, extra, command_name, sample=moment if systems else None)
        print(f"  {'wall time [s]':<50} {s['wall']:8.1f}")
        print(f"  {'runs':<50} {s['runs']:8d}")
        print(f"  {'control steps, physics steps [millions]':<50} {s['control_steps'] / 1e6:8.2f} "
              f"{s['physics_steps'] / 1e6:8.2f}")
        print(f"  {'physics steps per second [millions]':<50} {s['physics_steps'] / s['wall'] / 1e6:8.3f}")
        print(f"  {'wall time per physics step [us]':<50} {s['wall'] / s['physics_steps'] * 1e6:8.2f}")
        by_system = s["physics_steps_by_system"]
        # the nominal plants before the run (it measures into floors any system they lack)
        nominal = physics_floor(by_system, floors, args.repeat)
        during = s["floor_samples"]
        earlier, after = own_plants_floor(s["physics_steps_by_plant"], s["plant_options"],
                                          [floors, *(costs for _, costs in during)], args.repeat)
        before, moments = earlier[0], [*earlier, after]
        floor = run_mean([0.0, *(ran for ran, _ in during), s["wall"]], moments)
        sampled = (f"{len(during)} moments during it, {min(earlier[1:]):.1f}-{max(earlier[1:]):.1f}; "
                   if during else "")
        print(f"  {'physics floor: the rollout of these steps [s]':<50} {floor:8.1f}   (no controller, "
              f"{ROLLOUT_THREADS} threads, on the runs' own plants, the mean over the run; "
              f"{before:.1f} before it, {sampled}{after:.1f} after; {nominal:.1f} before on the "
              "systems' nominal plants)")
        print(f"  {'wall / floor':<50} {s['wall'] / floor:8.2f}   (target <= 1.5; "
              f"{s['wall'] / max(moments):.2f}-{s['wall'] / min(moments):.2f} "
              f"at the slowest and the quickest moment; the run stopped {s['paused']:.1f} s for them)")
        print(f"  {'peak memory of the run and its workers [MB]':<50} {s['peak_memory'] / 2**20:8.0f}"
              "   (target < 2048)", flush=True)
    if not (args.envs or args.suite or args.sweep):
        print("longer studies: --systems with more systems, --duration 10 (steadier figures), --envs (the "
              "vector environment), --suite (the default suite against its physics floor)")
    return 0
