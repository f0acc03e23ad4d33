r"""Cases and the objective of tuning a controller's gains and parameters (``python -m bench tune``).

A *tuning point* is ``{name: value}`` over the tuned names: gains ``k1``..``k4`` (one value for
every axis, [1/s]) and the controller's declared parameters. A *tuning case* is a suite case
(system, controller, scenario, trajectory, seed) plus its ``point``; it runs as the suite's case
would with the point's gains and parameters, on the batched path, and leaves the suite's row
with the point (:mod:`flatloops.runner.rows`).

The objective of a point over its cases (:func:`objective`) is the median, or the CVaR at
``alpha`` (the mean of the worst ``alpha`` fraction), of each case's steady-state ``rms_e13``,
a case that did not end ``ok`` (a divergence, a failure, no steady part) counting as
:data:`FAILED` [rad or m], plus ``effort_weight`` times the median effort (the integral of
:math:`|u|^2`): lower is better.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flatloops.estimators.loading import estimator_source, resolve_estimator
from flatloops.runner.statistics import row_error
from flatloops.runner.sweeps import point_arguments
from flatloops.scenarios import compose, is_random

#: the error a case that did not end ok counts as [rad or m]: above any run that tracks at all
FAILED = 1e3
#: the objectives by name
OBJECTIVES = ("median", "cvar")


def tuning_cases(
    system: str, spec, points: list[dict], scenarios, trajectories, seeds: int, fixed: dict | None = None,
    estimator=None,
) -> list[dict]:
    """Every (point, scenario, trajectory, seed) of ``spec`` (a ControllerSpec) on ``system``;
    a random scenario gets seeds 0..seeds-1, the others seed 0. ``fixed``: controller parameters
    held fixed (as ``params``). ``estimator``: the estimator of the scenarios with sensing (a
    name; default truth)."""
    own = spec.own_parameters(fixed or {})
    cases = []
    for point in points:
        for scenario in scenarios:
            for trajectory in trajectories:
                for seed in range(seeds if is_random(scenario, system) else 1):
                    case = {
                        "system": system,
                        **spec.case_fields(),
                        "scenario": scenario,
                        "trajectory": trajectory,
                        "seed": seed,
                        "point": dict(point),
                    }
                    if estimator is not None and compose(tuple(scenario.split("+")), system).sensors:
                        case.update(resolve_estimator(estimator).case_fields())
                    cases.append(dict(case, params=own) if own else case)
    return cases


def tuning_arguments(case: dict, duration: float | None = None) -> dict:
    """The keyword arguments of :func:`~flatloops.runner.case.run_case` for a tuning case: a
    sweep point's (:func:`~flatloops.runner.sweeps.point_arguments`: its gains and parameters)
    under the case's named scenarios (a tuning point has no scenario magnitudes)."""
    scenarios = tuple(case["scenario"].split("+"))
    plain = {k: v for k, v in case.items() if k not in ("estimator", "estimator_source")}  # the scenario's
    return dict(point_arguments(plain, duration), scenarios=scenarios, conditions=None,  # sensors
                estimator=estimator_source(case))


def tuning_conditions(case: dict):
    """The :class:`~flatloops.scenarios.Conditions` of a tuning case (for planning batches)."""
    return compose(tuple(case["scenario"].split("+")), case["system"])


def run_tuning_case(case: dict, duration: float | None = None, record_dir: str | Path | None = None) -> dict:
    """The row of one tuning case (a case that cannot start is a row with status ``error``)."""
    from flatloops.runner.case import run_case
    from flatloops.runner.rows import row_from

    return row_from(case, lambda: run_case(**tuning_arguments(case, duration)), record_dir)


def run_tuning_cases(
    cases: list[dict], duration: float | None = None, record_dir: str | Path | None = None
) -> list[dict]:
    """The rows of tuning ``cases`` in batches, equal to :func:`run_tuning_case`'s but for
    ``wall_time``."""
    from flatloops.runner import batch_rows

    return batch_rows.run_rows(cases, duration, tuning_arguments, record_dir)


def case_error(row: dict) -> float:
    """A row's ``rms_e13``, or :data:`FAILED` when the run did not end ok with a finite one."""
    value = row_error(row)
    return FAILED if math.isnan(value) else value


def objective(
    rows: list[dict], kind: str = "median", alpha: float = 0.5, effort_weight: float = 0.0
) -> float:
    """The objective of a point over its rows (module docstring); lower is better."""
    errors = np.sort([case_error(r) for r in rows])
    if kind == "median":
        value = float(np.median(errors))
    elif kind == "cvar":
        worst = max(1, math.ceil(alpha * len(errors)))
        value = float(np.mean(errors[-worst:]))
    else:
        raise ValueError(f"unknown objective {kind!r}; known: {', '.join(OBJECTIVES)}")
    if effort_weight:
        efforts = [(r.get("metrics") or {}).get("effort") for r in rows]
        efforts = [e for e in efforts if e is not None and math.isfinite(e)]
        value += effort_weight * (float(np.median(efforts)) if efforts else FAILED)
    return value
