"""The cases of a comparison matrix, their rows (:mod:`flatloops.runner.rows`), and
:func:`evaluate`, the suite from Python.

The command line's ``suite`` writes these rows to ``results.jsonl``; :func:`evaluate` returns
them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flatloops.controllers import ControllerSpec, resolve
from flatloops.controllers.loading import case_source
from flatloops.errors import InvalidParameter
from flatloops.estimators.loading import estimator_source
from flatloops.runner.rows import case_key, row_from
from flatloops.runner.sim import DEFAULT_RATE, check_timing
from flatloops.scenarios import applies, compose, is_random, parse_scenario, parse_scenario_list
from flatloops.systems import SYSTEMS
from flatloops.util.io import finite_or_none


def matrix(systems, controllers, scenarios, trajectories, seeds: int, params=None,
           estimators=None) -> list[dict]:
    """Every case; a random scenario gets seeds 0..seeds-1, the others seed 0.

    ``controllers`` are labels (strings) or :class:`~flatloops.controllers.ControllerSpec`; a
    controller that declares the systems it supports gets cases on those only. ``params``:
    controller parameters by name;
    each case gets (as ``params``) those its controller declares (specs only).
    ``estimators``: names of estimators, a matrix axis for the scenarios with sensing (each case
    then names its ``estimator``; one the system does not support is left out); default: every
    built-in one the system supports. Scenarios without sensing have no estimator axis.
    """
    params = params or {}
    cases = []
    for system in systems:
        for scenario in scenarios:
            if not applies(scenario, system):  # a scenario of some systems only (rov's failure)
                continue
            random = is_random(scenario, system)
            for controller in controllers:
                own, named = {}, {"controller": controller}
                if isinstance(controller, ControllerSpec):
                    if not controller.supports(system):
                        continue
                    own = controller.own_parameters(params)
                    named = controller.case_fields()
                for estimator in _estimators(scenario, system, estimators):
                    for trajectory in trajectories:
                        for seed in range(seeds if random else 1):
                            case = {"system": system, **named, "scenario": scenario,
                                    "trajectory": trajectory, "seed": seed}
                            if estimator is not None:
                                case.update(estimator.case_fields())
                            cases.append(dict(case, params=own) if own else case)
    return cases


def _estimators(scenario: str, system: str, names) -> list:
    """The estimators of ``scenario`` on ``system`` (specs): [None] without sensing, else ``names``
    (names or specs; default every built-in) that support it."""
    from flatloops.estimators import built_in_for, resolve_estimator

    if case_conditions({"scenario": scenario, "system": system}).sensors is None:
        return [None]
    specs = [resolve_estimator(name) for name in (built_in_for(system) if names is None else names)]
    return [spec for spec in specs if spec.supports(system)]


def run_row(case: dict, duration: float | None = None, record_dir: str | Path | None = None,
            controller=None, estimator=None) -> dict:
    """Run one case and return its row. ``controller`` (a spec or factory) replaces the one the
    case names, for controllers that are objects rather than importable names.

    A run that cannot start (a controller that fails to build or returns the wrong shape at
    t = 0) gives a row with status ``error`` and the reason, not an exception.
    """
    from flatloops.runner.case import run_case

    spec = resolve(case_source(case) if controller is None else controller)
    return row_from(case, lambda: run_case(**case_arguments(case, duration, spec, estimator)), record_dir)


def case_arguments(case: dict, duration: float | None = None, controller=None, estimator=None) -> dict:
    """The keyword arguments of :func:`~flatloops.runner.case.run_case` (and ``start_case``) for a
    suite case (with its ``settings``, if any: gains, rate, matching, as :func:`evaluate` gives)."""
    settings = case.get("settings", {})
    given = {k: settings[k] for k in ("k1", "k2", "k_more", "rate", "match") if k in settings}
    return {"system": case["system"], "trajectory": case["trajectory"], "duration": duration,
            "controller": case_source(case) if controller is None else controller,
            "scenarios": tuple(case["scenario"].split("+")), "seed": case["seed"],
            "params": case.get("params"),
            "estimator": (estimator if estimator is not None and "estimator" in case
                          else estimator_source(case)),
            "estimator_params": case.get("estimator_params"), **given}


def case_conditions(case: dict):
    """The :class:`~flatloops.scenarios.Conditions` of a suite case (its rate and delay, for
    planning batches)."""
    return compose(tuple(case["scenario"].split("+")), case["system"])


def run_rows(cases: list[dict], duration: float | None = None,
             record_dir: str | Path | None = None) -> list[dict]:
    """The rows of suite ``cases`` in batches (:func:`flatloops.runner.batch_rows.run_rows`), equal to
    :func:`run_row`'s but for ``wall_time``."""
    from flatloops.runner import batch_rows

    return batch_rows.run_rows(cases, duration, case_arguments, record_dir)


def evaluate(controller, system: str = "arm", trajectories=None, scenarios=("nominal",), seeds: int = 1,
             duration: float | None = None, params: dict | None = None, k1=None, k2=None, k_more=None,
             rate: float | None = None, match: bool = True, jobs: int = 1,
             timeout: float | None = None, estimator=None,
             estimator_params: dict | None = None) -> list[dict]:
    """Run ``controller`` the way ``python -m bench suite`` does and return the rows.

    Takes what a single run takes (``python -m bench SYSTEM --traj N ...``), and refuses what
    the command line refuses, by raising the :class:`~flatloops.errors.InvalidParameter` whose
    message the command line prints (an unknown system, trajectory, scenario, parameter name,
    a bad gain, rate or duration), before any run.

    Args:
        controller: a built-in or entry-point name, ``module:attribute``, or the factory itself
            (a :class:`~flatloops.controllers.Controller` subclass); rows carry its one label
            (:class:`~flatloops.controllers.ControllerSpec`), the command line's too.
        system: a system name, or several as a list.
        trajectories: trajectory numbers (default: all of each system's).
        scenarios: scenarios, a list or one string: ``","`` lists, ``"+"`` composes
            (``"nominal,mismatch+noise"`` or ``["nominal", "mismatch+noise"]``: two scenarios).
        seeds: seeds per random scenario (noise): 0..seeds-1.
        duration: simulated time per run [s] (default: each system's).
        params: the controller's own parameters by name (``setup.params``; each row carries
            them as ``params``); a name the controller does not declare is refused.
        k1, k2: flatness gains [1/s], one per axis or one for all (``--k1``, ``--k2``; default:
            each system's); ``k_more``: gains of stages 3, 4, ... (``--k3``, ...).
        rate: control rate [Hz] (``--rate``; default 1000, a scenario such as ``slow`` sets its own).
        match: False hands the gains to backstepping as they are (``--no-match``).
        jobs: processes to run the cases in (the suite's ``--jobs``); the rows are the same.
            With more than one, or with a ``timeout``, the runs go to worker processes
            (:func:`flatloops.runner.pool.run_tasks`): a run that hangs or kills its process
            costs only its own row (status ``timeout`` or ``crashed``); with ``jobs=1`` and no
            timeout they run in this process.
        timeout: wall seconds per run (None: no limit); a run past it gets the status
            ``timeout`` and the samples until then.
        estimator: for the scenarios with sensing, the estimator (a name, ``module:attribute``,
            the class; default ``truth``); a list of them is a matrix axis. Refused when no
            scenario has sensing (it would read nothing) or on a system it does not support.
        estimator_params: the estimator's own parameters by name.

    Returns:
        One row per case (see the module docstring), in the suite's order; rows run with other
        gains, rate or matching than the defaults carry them as ``settings``.
    """
    from flatloops.controllers.loading import check_parameters
    from flatloops.estimators import resolve_estimator

    spec = resolve(controller)
    systems = [system] if isinstance(system, str) else list(system)
    given_estimators = None if estimator is None else [
        resolve_estimator(e) for e in (estimator if isinstance(estimator, (list, tuple)) else [estimator])]
    if isinstance(scenarios, str):
        scenarios = parse_scenario_list(scenarios)
    else:
        scenarios = ["+".join(parse_scenario(s)) for s in scenarios]
    if not (isinstance(seeds, int) and seeds >= 1):
        raise InvalidParameter(f"seeds must be a whole number >= 1, got {seeds!r}")
    if not (isinstance(jobs, int) and jobs >= 1):
        raise InvalidParameter(f"jobs must be a whole number >= 1, got {jobs!r}")
    if timeout is not None and not (isinstance(timeout, (int, float)) and 0 < timeout < np.inf):
        raise InvalidParameter(f"timeout must be a finite number of seconds > 0 or None, got {timeout!r}")
    params = dict(params or {})
    settings = {key: value for key, value in (("k1", k1), ("k2", k2), ("k_more", k_more), ("rate", rate))
                if value is not None}
    if not match:
        settings["match"] = False
    settings = finite_or_none(_plain(settings))
    plan = []
    for name in systems:
        sys_ = SYSTEMS.get(name)
        spec.check_system(name)
        check_parameters([spec], [name], params)
        _check_gains(sys_, settings)
        numbers = sys_.trajectories.keys() if trajectories is None else list(trajectories)
        for number in numbers:
            sys_.trajectories.get(number)  # an unknown number is bad input, not a failed row
        for scenario in scenarios:
            conditions = compose(tuple(scenario.split("+")), name)
            if rate is not None and conditions.rate is not None:
                raise InvalidParameter(f"rate {rate:g} conflicts with the scenario {scenario!r}, which "
                                       f"controls at {conditions.rate:g} Hz; drop one of them")
            run_rate = conditions.rate or (DEFAULT_RATE if rate is None else rate)
            check_timing(sys_.duration if duration is None else duration, run_rate, sys_.n)
        if given_estimators is not None:
            if not any(compose(tuple(sc.split("+")), name).sensors for sc in scenarios):
                raise InvalidParameter(f"estimator {given_estimators[0].label!r} needs the sensors' "
                                       "readings: add the sensing scenario (scenarios='sensing', composable)")
            for est in given_estimators:
                est.check_system(name)
        cases = matrix([name], [spec], scenarios, numbers, seeds, estimators=given_estimators)
        if estimator_params:
            cases = [dict(c, estimator_params=dict(estimator_params)) if "estimator" in c else c
                     for c in cases]
        plan += [dict(case, params=params) if params else case for case in cases]
    if settings:
        plan = [dict(case, settings=settings) for case in plan]
    overrides = {e.label: e for e in given_estimators or ()}
    return _run_evaluation(plan, duration, spec, jobs, timeout, overrides)


def _plain(settings: dict) -> dict:
    """Gains as lists of floats (JSON), one value or one per axis as given."""
    out = {}
    for key, value in settings.items():
        if key in ("k1", "k2"):
            out[key] = [float(v) for v in np.atleast_1d(value)]
        elif key == "k_more":
            out[key] = [None if k is None else [float(v) for v in np.atleast_1d(k)] for k in value]
        else:
            out[key] = value
    return out


def _check_gains(system, settings: dict) -> None:
    """Refuse gains of the wrong length or sign for ``system`` (as ``--k1`` does)."""
    from flatloops.method.gains import Gains

    more = settings.get("k_more")
    if more is not None and len(more) != system.stages - 2:
        raise InvalidParameter(f"k_more has {len(more)} entries; {system.name} has {system.stages} stages, "
                               f"so {system.stages - 2} (stages 3 and on)")
    Gains.of(settings.get("k1", system.k1), settings.get("k2", system.k2), system.n,
             *[m if m is not None else d for m, d in zip(more or [None] * len(system.more_gains),
                                                           system.more_gains, strict=True)])


def _evaluation_task(cases: list[dict], duration, spec, estimators=None) -> list[dict]:
    from flatloops.runner import batch_rows

    def arguments(case, duration):
        return case_arguments(case, duration, spec, (estimators or {}).get(case.get("estimator")))

    return batch_rows.run_rows(cases, duration, arguments)


def _run_evaluation(cases: list[dict], duration, spec, jobs: int, timeout: float | None,
                    estimators: dict | None = None) -> list[dict]:
    """The rows of ``cases`` in the suite's batches, on ``jobs`` processes, in order
    (``estimators``: the estimator specs given as objects, by label)."""
    from flatloops.runner.batch_rows import plan

    tasks = plan(cases, duration, case_conditions)
    if jobs == 1 and timeout is None:
        rows = [row for task in tasks for row in _evaluation_task(task, duration, spec, estimators)]
    else:
        from flatloops.runner.pool import run_tasks

        rows = []
        run_tasks(tasks, _evaluation_task, (duration, spec, estimators), min(jobs, len(tasks)),
                  lambda _, task_rows: rows.extend(task_rows), timeout)
    order = {case_key(case): i for i, case in enumerate(cases)}
    return sorted(rows, key=lambda row: order[case_key(row)])


def compare(controller, against="flatness", system="arm", trajectories=None, scenarios=("nominal",),
            seeds: int = 1, duration: float | None = None, jobs: int = 1,
            timeout: float | None = None) -> dict:
    """Run ``controller`` and ``against`` (a built-in, say) on the same cases, as :func:`evaluate`
    runs each (same arguments), and compare them pair by pair per system: ``{system:
    Comparison}`` (:mod:`flatloops.runner.comparison`: the median of the per-case ratios and the
    probability of improvement with their intervals, the Wilcoxon test, a verdict)."""
    from flatloops.runner.comparison import compare_rows

    mine = evaluate(controller, system, trajectories, scenarios, seeds, duration, jobs=jobs, timeout=timeout)
    theirs = evaluate(against, system, trajectories, scenarios, seeds, duration, jobs=jobs, timeout=timeout)
    a, b = resolve(controller).label, resolve(against).label
    systems = list(dict.fromkeys(r["system"] for r in mine))
    return {s: compare_rows([r for r in mine if r["system"] == s], [r for r in theirs if r["system"] == s],
                            a, b) for s in systems}
