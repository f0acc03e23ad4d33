"""A conformance check for controller authors: ``flatloops.testing.check_controller(MyController)``
or ``python -m bench check-controller mypkg.ctrl:MyController``.

On each system the controller declares (every system when it declares none) it runs a short
case twice (trajectory 3, the noise scenario, seed 0) and checks that:

- it builds from a :class:`~flatloops.controllers.Setup` and has ``step``;
- every ``step`` returns an input of shape (n,) that is finite, and diagnostics, when given, of
  shape (n,) (``x46_star``, ``x46_star_dot``) or a finite number (``lyapunov``);
- it never changes the plant: MuJoCo's state, inputs, applied forces and model parameters are
  the same after each ``step`` as before it (the plant is not among its arguments, but a
  controller could still find it through global state);
- it is deterministic: the second run gives bitwise the same inputs;
- it finishes the short run without raising;
- the batched path (the suite's and sweeps', :mod:`flatloops.runner.batch`) gives bitwise the inputs of
  single runs, on :data:`BATCH_COPIES` copies of the short case with different noise seeds: a
  ``columns = True`` step that is not elementwise over the copies (a norm over the whole array,
  say) is caught here, by name, instead of giving suite rows that differ from single runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flatloops.controllers import as_output, resolve
from flatloops.errors import InvalidParameter
from flatloops.runner.case import prepare_case
from flatloops.runner.sim import Episode
from flatloops.systems import SYSTEMS

CHECK_TRAJECTORY, CHECK_SCENARIO, CHECK_DURATION = 3, "noise", 0.5
BATCH_COPIES = 4  #: copies of the batched check (seeds 0..3), the fewest a suite batches


@dataclass
class CheckReport:
    """What :func:`check_controller` found: ``problems`` (one line each) per system checked."""

    label: str
    systems: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def __str__(self) -> str:
        head = f"controller {self.label!r} on {', '.join(self.systems)}: "
        if self.ok:
            return head + "all checks passed"
        return head + f"{len(self.problems)} problem(s)\n" + "\n".join(f"  - {p}" for p in self.problems)


def _plant_snapshot(plant) -> list[np.ndarray]:
    d, m = plant.data, plant.model
    return [a.copy() for a in (d.qpos, d.qvel, d.act, d.ctrl, d.qfrc_applied, d.xfrc_applied, m.body_mass,
                               m.body_inertia, m.body_ipos, m.actuator_ctrlrange, m.dof_damping,
                               np.array([m.opt.timestep, d.time]))]


def _run(spec, system, duration: float) -> tuple[list[np.ndarray], list[str]]:
    """One checked run: the inputs of every step and the problems found (first of each kind)."""
    case = prepare_case(system, CHECK_TRAJECTORY, duration, scenarios=(CHECK_SCENARIO,), seed=0)
    n, problems, inputs = system.n, [], []
    where = f"{system.name}"
    with case.plant as plant:
        try:
            controller = spec.build(case.setup(system.default_gains()))
        except InvalidParameter as exc:
            return inputs, [f"{where}: {exc}"]
        episode = Episode(plant, case.reference, case.t, case.rate, n, case.trajectory.initial_state(),
                          case.noise, case.delay, spec.label)
        while True:
            t, x13, x46, ref = episode.observe()
            before = _plant_snapshot(plant)
            try:
                out = as_output(controller.step(t, x13, x46, ref))
            except Exception as exc:
                problems.append(f"{where}: step raised {type(exc).__name__}: {exc} at t = {t:.4f} s")
                break
            if any(not np.array_equal(a, b, equal_nan=True) for a, b in zip(before, _plant_snapshot(plant),
                                                                              strict=True)):
                problems.append(f"{where}: step changed the plant's MuJoCo data or model at t = {t:.4f} s")
                break
            bad = _bad_output(out, n, episode.inputs)
            if bad:
                problems.append(f"{where}: {bad} at t = {t:.4f} s")
                break
            inputs.append(out.u.copy())
            if not episode.apply(out):
                if episode.failure is not None:
                    problems.append(f"{where}: the short run failed: {episode.failure}")
                break
    return inputs, problems


def _bad_output(out, n: int, inputs: int) -> str | None:
    if out.u.shape != (inputs,):
        return f"u has shape {out.u.shape}, needs ({inputs},)"
    if not np.all(np.isfinite(out.u)):
        return f"u is not finite ({out.u})"
    for name in ("x46_star", "x46_star_dot"):
        value = getattr(out, name)
        if value is not None and np.shape(value) != (n,):
            return f"{name} has shape {np.shape(value)}, needs ({n},)"
    if out.lyapunov is not None and not (np.ndim(out.lyapunov) == 0 and np.isfinite(out.lyapunov)):
        return f"lyapunov is {out.lyapunov!r}, needs a finite number"
    return None


def check_controller(controller, systems=None, duration: float = CHECK_DURATION) -> CheckReport:
    """Check ``controller`` (a spec, a name or a factory) on ``systems`` (default: those it
    declares, or all) and return the :class:`CheckReport`."""
    spec = resolve(controller)
    names = list(systems) if systems is not None else list(spec.systems or SYSTEMS.keys())
    report = CheckReport(spec.label, names)
    for name in names:
        spec.check_system(name)
        system = SYSTEMS.get(name)
        first, problems = _run(spec, system, duration)
        report.problems += problems
        if problems:
            continue
        second, problems = _run(spec, system, duration)
        report.problems += problems
        differ = [k for k, (a, b) in enumerate(zip(first, second, strict=True)) if not np.array_equal(a, b)]
        if not problems and differ:
            report.problems.append(f"{name}: not deterministic: two runs with seed 0 differ first at step "
                                   f"{differ[0]}")
        if not report.problems:
            report.problems += _batched_problems(spec, system, duration)
    return report


def _batched_problems(spec, system, duration: float) -> list[str]:
    """The batched path against single runs, copy by copy (module docstring)."""
    from flatloops.runner.batch_rows import simulate_started
    from flatloops.runner.case import run_case, start_case

    seeds = range(BATCH_COPIES)
    started = [start_case(system, CHECK_TRAJECTORY, duration, controller=spec, scenarios=(CHECK_SCENARIO,),
                          seed=seed) for seed in seeds]
    cases = [s.case for s in started]
    counts: dict = {}
    try:
        runs = simulate_started(started, counts=counts)
    except Exception as exc:
        return [f"{system.name}: the batched path failed: {type(exc).__name__}: {exc}"]
    finally:
        for c in cases:
            c.plant.close()
    how = "vectorised" if counts.get("vectorised") else "copy by copy"
    for seed, run in zip(seeds, runs, strict=True):
        single = run_case(system, CHECK_TRAJECTORY, duration, controller=spec, scenarios=(CHECK_SCENARIO,),
                          seed=seed).run
        for name in ("u", "e13", "e46", "lyapunov"):
            a, b = getattr(run, name), getattr(single, name)
            if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
                steps = min(len(a), len(b))
                first = next((k for k in range(steps)
                              if not np.array_equal(a[k], b[k], equal_nan=True)), steps)
                return [f"{system.name}: the batched path ({how}) and single runs differ: copy {seed} (seed "
                        f"{seed}) {name} first differs at step {first}; a columns = True step must be "
                        "elementwise over the copies axis"]
    return []
