"""Rows of results: the cases of a matrix, one row per run, and :func:`evaluate`, the suite
from Python.

A *case* is ``{"system", "controller", "scenario", "trajectory", "seed"}`` (``scenario`` joins
composed scenarios with ``+``; ``controller`` is the label of the controller, e.g. ``flatness``
or ``mypkg.ctrl:MyController``). A *row* is the case plus ``status``, ``metrics`` (the
:class:`~flatloops.metrics.Metrics` as a dict, non-finite numbers as None; None when the run
could not start), ``failure`` (the reason, or None) and ``wall_time`` [s]. The command line's
``suite`` writes these rows to ``results.jsonl``; :func:`evaluate` returns them.
"""

from __future__ import annotations

import time
from pathlib import Path

from flatloops.controllers import ControllerSpec, resolve
from flatloops.errors import FlatloopsError, InvalidParameter
from flatloops.io import file_stem, finite_or_none
from flatloops.scenarios import compose, is_random
from flatloops.sim import DEFAULT_RATE, check_timing
from flatloops.systems import SYSTEMS


def case_key(case: dict) -> str:
    """``system/controller/scenario/trajectory/seed``: a case's identity in a results file (a
    sweep case adds its point, ``.../k1=5,payload_mass=0.1``)."""
    key = f"{case['system']}/{case['controller']}/{case['scenario']}/{case['trajectory']}/{case['seed']}"
    if "point" in case:
        from flatloops.sweeps import point_key

        key += "/" + point_key(case["point"])
    return key


def matrix(systems, controllers, scenarios, trajectories, seeds: int, params=None) -> list[dict]:
    """Every case; a random scenario gets seeds 0..seeds-1, the others seed 0.

    ``controllers`` are labels (strings) or :class:`ControllerSpec`; a controller that declares
    the systems it supports gets cases on those only. ``params``: controller parameters by name;
    each case gets (as ``params``) those its controller declares (specs only).
    """
    params = params or {}
    cases = []
    for system in systems:
        for scenario in scenarios:
            random = is_random(scenario, system)
            for controller in controllers:
                own = {}
                if isinstance(controller, ControllerSpec):
                    if not controller.supports(system):
                        continue
                    own = controller.own_parameters(params)
                    controller = controller.label
                for trajectory in trajectories:
                    for seed in range(seeds if random else 1):
                        case = {"system": system, "controller": controller, "scenario": scenario,
                                "trajectory": trajectory, "seed": seed}
                        cases.append(dict(case, params=own) if own else case)
    return cases


def run_row(case: dict, duration: float | None = None, record_dir: str | Path | None = None,
            controller=None) -> dict:
    """Run one case and return its row. ``controller`` (a spec or factory) replaces the one the
    case names, for controllers that are objects rather than importable names.

    A run that cannot start (a controller that fails to build or returns the wrong shape at
    t = 0) gives a row with status ``error`` and the reason, not an exception.
    """
    from flatloops.case import run_case

    spec = resolve(case["controller"] if controller is None else controller)
    return row_from(case, lambda: run_case(**case_arguments(case, duration, spec)), record_dir)


def case_arguments(case: dict, duration: float | None = None, controller=None) -> dict:
    """The keyword arguments of :func:`~flatloops.case.run_case` (and ``start_case``) for a
    suite case."""
    return {"system": case["system"], "trajectory": case["trajectory"], "duration": duration,
            "controller": case["controller"] if controller is None else controller,
            "scenarios": tuple(case["scenario"].split("+")), "seed": case["seed"],
            "params": case.get("params")}


def case_conditions(case: dict):
    """The :class:`~flatloops.scenarios.Conditions` of a suite case (its rate and delay, for
    planning batches)."""
    return compose(tuple(case["scenario"].split("+")), case["system"])


def run_rows(cases: list[dict], duration: float | None = None,
             record_dir: str | Path | None = None) -> list[dict]:
    """The rows of suite ``cases`` in batches (:func:`flatloops.batch_rows.run_rows`), equal to
    :func:`run_row`'s but for ``wall_time``."""
    from flatloops import batch_rows

    return batch_rows.run_rows(cases, duration, case_arguments, record_dir)


def row_from(case: dict, run, record_dir: str | Path | None = None) -> dict:
    """The row of ``case`` from ``run()`` (which returns a :class:`~flatloops.case.CaseResult`),
    timed, written as a recording into ``record_dir`` if given; a run that cannot start
    (:class:`~flatloops.errors.FlatloopsError`) is a row with status ``error`` and the reason."""
    started = time.perf_counter()
    try:
        result = run()
    except FlatloopsError as exc:
        return error_row(case, exc, time.perf_counter() - started)
    return result_row(case, result, time.perf_counter() - started, record_dir)


def error_row(case: dict, exc: Exception, wall_time: float) -> dict:
    """The row of a case that could not start."""
    return dict(case, status="error", metrics=None, failure=str(exc), wall_time=wall_time)


def result_row(case: dict, result, wall_time: float, record_dir: str | Path | None = None) -> dict:
    """The row of ``case`` from its :class:`~flatloops.case.CaseResult`, recorded into
    ``record_dir`` if given."""
    from flatloops.case import record_case

    row = dict(case, status=result.run.status, metrics=result.metrics.as_dict(),
               failure=str(result.run.failure) if result.run.failure else None, wall_time=wall_time)
    if record_dir is not None:
        record_case(result, Path(record_dir) / (file_stem(case_key(case)) + ".rrd"))
    return finite_or_none(row)


def evaluate(controller, system: str = "arm", trajectories=None, scenarios=("nominal",), seeds: int = 1,
             duration: float | None = None, params: dict | None = None) -> list[dict]:
    """Run ``controller`` the way ``python -m bench suite`` does and return the rows.

    Args:
        controller: a built-in or entry-point name, ``module:attribute``, or the factory itself
            (a :class:`~flatloops.controllers.Controller` subclass); its rows are labelled
            with its ``name`` (or ``module:qualname``) unless given by a string.
        system: a system name, or several as a list.
        trajectories: trajectory numbers (default: all of each system's).
        scenarios: scenario names; ``"a+b"`` composes.
        seeds: seeds per random scenario (noise): 0..seeds-1.
        duration: simulated time per run [s] (default: each system's).
        params: the controller's own parameters by name (``setup.params``; each row carries
            them as ``params``).

    Returns:
        One row per case (see the module docstring), in the suite's order.
    """
    spec = resolve(controller)
    systems = [system] if isinstance(system, str) else list(system)
    scenarios = [scenarios] if isinstance(scenarios, str) else list(scenarios)
    if not (isinstance(seeds, int) and seeds >= 1):
        raise InvalidParameter(f"seeds must be a whole number >= 1, got {seeds!r}")
    plan = []
    for name in systems:
        sys_ = SYSTEMS.get(name)
        spec.check_system(name)
        numbers = sys_.trajectories.keys() if trajectories is None else list(trajectories)
        for number in numbers:
            sys_.trajectories.get(number)  # an unknown number is bad input, not a failed row
        for scenario in scenarios:
            conditions = compose(tuple(scenario.split("+")), name)
            check_timing(sys_.duration if duration is None else duration, conditions.rate or DEFAULT_RATE,
                         sys_.n)
        plan += [dict(case, params=dict(params)) if params else case
                 for case in matrix([name], [spec], scenarios, numbers, seeds)]
    return [run_row(case, duration, controller=spec) for case in plan]
