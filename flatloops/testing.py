"""A conformance check for controller authors: ``flatloops.testing.check_controller(MyController)``
or ``python -m bench check-controller mypkg.ctrl:MyController``; and its twin for estimators,
:func:`check_estimator` (``python -m bench check-estimator mypkg.est:MyEstimator``).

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
    kind: str = "controller"  #: what was checked: a controller or an estimator

    @property
    def ok(self) -> bool:
        return not self.problems

    def __str__(self) -> str:
        head = f"{self.kind} {self.label!r} on {', '.join(self.systems)}: "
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
    supports: declares, or all it does not refuse) and return the :class:`CheckReport`."""
    spec = resolve(controller)
    names = list(systems) if systems is not None else [name for name in spec.systems or SYSTEMS.keys()
                                                        if spec.supports(name)]
    report = CheckReport(spec.label, names)
    for name in names:
        spec.check_system(name)
        system = SYSTEMS.get(name)
        report.problems += _twice(_run, spec, system, duration, "step")
        if not report.problems:
            report.problems += _batched_problems(spec, system, duration)
    return report


def _twice(run, spec, system, duration: float, unit: str) -> list[str]:
    """The problems of ``run(spec, system, duration)`` (its outputs, its problems), run twice:
    its own, then whether the two runs' outputs differ (the first ``unit`` where they do)."""
    first, problems = run(spec, system, duration)
    if problems:
        return problems
    second, problems = run(spec, system, duration)
    differ = [k for k, (a, b) in enumerate(zip(first, second, strict=True)) if not np.array_equal(a, b)]
    if not problems and differ:
        problems.append(f"{system.name}: not deterministic: two runs with seed 0 differ first at {unit} "
                        f"{differ[0]}")
    return problems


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


# -- the estimator's twin --------------------------------------------------------------------

ESTIMATOR_SCENARIO, ESTIMATOR_DURATION = "sensing", 1.0  #: long enough for a DVL reading and a fix


class _Checked:
    """An estimator under check: each call's output checked (shape, finite, covariance) and the
    plant compared before and after it; the first problem kept."""

    columns = False

    def __init__(self, estimator, plant, n13: int, where: str):
        self.estimator, self.plant, self.n13, self.where = estimator, plant, n13, where
        self.name = getattr(estimator, "name", "") or type(estimator).__name__
        self.problem: str | None = None
        self.outputs: list[np.ndarray] = []

    @classmethod
    def batch(cls, estimators):
        from flatloops.estimators import LoopedEstimators

        return LoopedEstimators(estimators)

    @property
    def setup(self):
        return self.estimator.setup

    def estimate(self, t, readings, u):
        from flatloops.estimators.base import as_estimate

        before = _plant_snapshot(self.plant)
        out = self.estimator.estimate(t, readings, u)
        if any(not np.array_equal(a, b, equal_nan=True) for a, b in zip(before, _plant_snapshot(self.plant),
                                                                          strict=True)):
            self._note(f"estimate changed the plant's MuJoCo data or model at t = {t:.4f} s")
        try:
            est = as_estimate(out, self.n13)
        except ValueError as exc:
            self._note(f"estimate {exc} at t = {t:.4f} s")
            raise
        if not (np.all(np.isfinite(est.x13)) and np.all(np.isfinite(est.x46))):
            self._note(f"the estimate is not finite at t = {t:.4f} s")
        cov = est.covariance
        size = 2 * self.n13
        if cov is not None:
            if cov.shape != (size, size):
                self._note(f"the covariance has shape {cov.shape}, needs ({size}, {size}), at t = {t:.4f} s")
            elif not np.allclose(cov, cov.T, rtol=1e-9, atol=1e-15):
                self._note(f"the covariance is not symmetric at t = {t:.4f} s")
            elif np.linalg.eigvalsh(cov).min() < -1e-12 * max(1.0, np.abs(cov).max()):
                self._note(f"the covariance is not positive semi-definite at t = {t:.4f} s")
        self.outputs.append(np.concatenate([est.x13, est.x46]))
        return est

    def _note(self, problem: str) -> None:
        if self.problem is None:
            self.problem = f"{self.where}: {problem}"


def _estimated_run(spec, system, duration: float) -> tuple[list[np.ndarray], list[str]]:
    """One checked run of estimator ``spec`` with flatness: every estimate and the problems found."""
    from flatloops.controllers import resolve as resolve_controller

    case = prepare_case(system, CHECK_TRAJECTORY, duration, scenarios=(ESTIMATOR_SCENARIO,), seed=0)
    where = system.name
    with case.plant as plant:
        law = resolve_controller("flatness").build(case.setup(system.default_gains()))
        try:
            estimator = spec.build(case.estimator_setup(law))
        except InvalidParameter as exc:
            return [], [f"{where}: {exc}"]
        n13 = len(case.trajectory.initial_state()[0])
        checked = _Checked(estimator, plant, n13, where)
        episode = Episode(plant, case.reference, case.t, case.rate, system.n, case.trajectory.initial_state(),
                          None, case.delay, "flatness", sensors=case.sensors, estimator=checked, seed=0)
        while True:
            observed = episode.observe()
            if observed is None or checked.problem is not None:
                break
            if not episode.apply(law.step(*observed)):
                break
    problems = [checked.problem] if checked.problem else []
    if not problems and episode.failure is not None:
        problems.append(f"{where}: the short run failed: {episode.failure}")
    return checked.outputs, problems


def check_estimator(estimator, systems=None, duration: float = ESTIMATOR_DURATION) -> CheckReport:
    """Check ``estimator`` (a spec, a name or a class) as :func:`check_controller` checks a
    controller: on each system it declares (default: those, or all) a short ``sensing`` run of
    trajectory 3 with flatness, twice: it builds from an
    :class:`~flatloops.estimators.EstimatorSetup`, returns finite ``(x13, x46)`` of the state's
    shapes (a covariance, if any, of shape (2 n, 2 n), symmetric, positive semi-definite), never
    changes the plant, is deterministic, and batched (``columns = True``) gives bitwise the
    estimates of single runs."""
    from flatloops.estimators import resolve_estimator

    spec = resolve_estimator(estimator)
    names = list(systems) if systems is not None else list(spec.systems or SYSTEMS.keys())
    report = CheckReport(spec.label, names, kind="estimator")
    if spec.truth:
        return report  # nothing to check: the runner hands over the state
    for name in names:
        spec.check_system(name)
        system = SYSTEMS.get(name)
        report.problems += _twice(_estimated_run, spec, system, duration, "instant")
        if not report.problems and spec.factory.__dict__.get("columns", False):
            report.problems += _batched_estimates(spec, system, duration)
    return report


def _batched_estimates(spec, system, duration: float) -> list[str]:
    """The batched estimates against single runs, copy by copy (trajectories 1-4, seeds 0-3:
    copies that differ, so that an estimator mixing them is caught)."""
    from flatloops.runner.batch_rows import simulate_started
    from flatloops.runner.case import run_case, start_case

    cases = [(1 + i, i) for i in range(BATCH_COPIES)]
    started = [start_case(system, traj, duration, scenarios=(ESTIMATOR_SCENARIO,), seed=seed, estimator=spec)
               for traj, seed in cases]
    try:
        runs = simulate_started(started)
    except Exception as exc:
        return [f"{system.name}: the batched path failed: {type(exc).__name__}: {exc}"]
    finally:
        for s in started:
            s.case.plant.close()
    for i, ((traj, seed), run) in enumerate(zip(cases, runs, strict=True)):
        single = run_case(system, traj, duration, scenarios=(ESTIMATOR_SCENARIO,), seed=seed,
                          estimator=spec).run
        for name in ("est_e13", "est_e46", "u"):
            a, b = getattr(run, name), getattr(single, name)
            if a.shape != b.shape or not np.array_equal(a, b, equal_nan=True):
                return [f"{system.name}: the batched estimates and single runs differ: copy {i} (trajectory "
                        f"{traj}, seed {seed}) {name}; a columns = True estimator must be elementwise over "
                        "the copies axis"]
    return []
