r"""Rows of many cases at once: the suite's and the sweep's cases in batches.

:func:`run_rows` starts every case as :func:`~flatloops.runner.case.run_case` would
(:func:`~flatloops.runner.case.start_case`), puts the cases that can step together in one
:func:`~flatloops.runner.batch.simulate_batch` (one system and controller class, the same control
instants and delay, one state shape, at least :data:`MIN_COPIES` of them) and runs any
other case alone. Each row equals the one of the one-run path (:func:`~flatloops.runner.evaluation.run_row`,
:func:`~flatloops.runner.sweeps.run_point`) in every field but ``wall_time``, which for a batched case
is its share of the batch's time (the batch's time over its copies) plus its own start.

:func:`plan` cuts a list of cases into such tasks for the executors (``bench.executors``):
cases of one system, controller, rate and delay, at most :func:`copies_per_task` a task (a
memory bound: a 40-s AUV copy keeps about 3.5 MB of samples), the costliest first.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np

from flatloops.controllers.vectorised import ColumnsMismatch
from flatloops.errors import FlatloopsError
from flatloops.runner.batch import batchable, simulate_batch, state_shape
from flatloops.runner.sim import DEFAULT_RATE
from flatloops.runner.watch import WATCH
from flatloops.trajectories import sampled as sampling

#: below this many copies a batch is slower than running them one by one (``bench perf``)
MIN_COPIES = 4
#: samples a task may keep [bytes]: with two workers, well under the 2 GB of the default suite
TASK_MEMORY = 400 * 2**20
#: the most copies one batch steps: sized to the cache, not to the copy count. A 128-point arm
#: sweep (each copy its own model: a payload each) in batches of 16, 32, 64 and 128 measured
#: 32.2-32.6, 24.1-26.5, 23.0-25.7 and 29.4-29.8 us per copy-step: past 64 copies the physics
#: (15.5-17.3 -> 21.8-22.0 us) loses more to the cache than the law's per-instant cost gains
#: (7.4-8.3 -> 7.6-7.8 us); the default suite's groups are 64
MAX_COPIES = 64

Arguments = Callable[[dict, float | None], dict]


def run_rows(cases: list[dict], duration: float | None, arguments: Arguments,
             record_dir: str | Path | None = None, threads: int = 1,
             min_copies: int = MIN_COPIES) -> list[dict]:
    """The rows of ``cases``, in order (module docstring). ``arguments(case, duration)`` gives
    the keyword arguments of :func:`~flatloops.runner.case.start_case` for a case (it may raise
    :class:`~flatloops.errors.FlatloopsError`: an ``error`` row, as the one-run path gives);
    ``threads``: MuJoCo threads per batch."""
    from flatloops.runner.case import start_case
    from flatloops.runner.rows import error_row, result_row

    rows: list[dict | None] = [None] * len(cases)
    groups: dict[tuple, list] = defaultdict(list)
    references: dict[tuple, list] = defaultdict(list)  # one object per distinct reference
    with sampling.sharing():  # equal references sampled once (flatloops.trajectories.sampled)
        for i, case in enumerate(cases):
            begun = time.perf_counter()
            try:
                started = start_case(**arguments(case, duration))
            except FlatloopsError as exc:
                rows[i] = error_row(case, exc, time.perf_counter() - begun)
                continue
            c = started.case
            alike = references[(started.system.name, c.trajectory.number, len(c.t), float(c.t[-1]))]
            same = [r for r in alike
                    if all(np.array_equal(a, b) for a, b in zip(r, c.reference, strict=True))]
            if same:
                c.reference = same[0]  # the samples are equal: share them (memory)
            else:
                alike.append(c.reference)
            key = (started.system.name, type(started.law), len(c.t), float(c.t[-1]), c.rate, c.delay,
                   c.plant.max_physics_dt, state_shape(c.plant.model), started.label, c.actuators,
                   c.velocity_limits, c.sensors, started.estimator_label, type(started.estimator))
            groups[key].append((i, started, time.perf_counter() - begun))
    for members in groups.values():
        plants = [s.case.plant for _, s, _ in members]
        runs = None
        begun = time.perf_counter()
        if len(members) >= min_copies and batchable(plants) and _columns_estimators(members):
            try:
                with WATCH.running(copies=len(members)):  # each copy's limit, added up
                    runs = _simulate(members, threads, record_dir is not None)
            except ColumnsMismatch:
                raise  # a columns form that differs from the copies' own steps: never hidden
            except FlatloopsError:  # a controller refused at t = 0, or the batch passed its limit:
                runs = None  # the one-run path words the rows, each with its own limit
        share = (time.perf_counter() - begun) / len(members)
        for k, (i, started, setup_time) in enumerate(members):
            WATCH.beat()  # alive between rows too (a recording each can take a second)
            if runs is None:
                started.case.plant.close()
                rows[i] = _alone(cases[i], duration, arguments, record_dir)
                continue
            with started.case.plant:
                rows[i] = result_row(cases[i], started.finish(runs[k]), setup_time + share, record_dir)
    return rows


def _columns_estimators(members) -> bool:
    """Whether the members' estimators (if any) take a batch's copies at once (the built-ins do;
    a user's estimator runs alone, each copy its own run)."""
    estimator = members[0][1].estimator
    return estimator is None or bool(type(estimator).__dict__.get("columns", False))


def _simulate(members, threads: int, keep_states: bool):
    return simulate_started([s for _, s, _ in members], threads, keep_states)


def simulate_started(started: list, threads: int = 1, keep_states: bool = False,
                     counts: dict | None = None):
    """:func:`~flatloops.runner.batch.simulate_batch` of cases started by
    :func:`~flatloops.runner.case.start_case` (alike: one system and controller class, the same
    instants and delay): their runs, in order."""
    cases = [s.case for s in started]
    first = cases[0]
    return simulate_batch([c.plant for c in cases], [s.law for s in started], [c.reference for c in cases],
                          first.t, first.rate, [c.trajectory.initial_state() for c in cases],
                          [c.noise for c in cases], first.delay, [s.label for s in started],
                          [c.input_bias for c in cases], nthread=threads, keep_states=keep_states,
                          counts=counts, actuators=first.actuators, velocity_limits=first.velocity_limits,
                          sensors=first.sensors,
                          estimators=None if started[0].estimator is None else [s.estimator for s in started],
                          seeds=[c.seed for c in cases])


def _alone(case: dict, duration, arguments: Arguments, record_dir) -> dict:
    from flatloops.runner.case import run_case
    from flatloops.runner.rows import row_from

    def run():
        return run_case(**arguments(case, duration))

    return row_from(case, run, record_dir)


# -- planning tasks ------------------------------------------------------------------------

def copies_per_task(steps: int, n: int) -> int:
    """How many copies of ``steps`` control steps on ``n`` axes one task may batch."""
    per_copy = (steps + 1) * 8 * (3 * n + 1) * 1.3  # e13, e46, u, V, and room for noise
    return max(1, min(MAX_COPIES, int(TASK_MEMORY // per_copy)))


def plan(cases: list[dict], duration: float | None, conditions: Callable[[dict], object],
         size: int | None = None) -> list[list[dict]]:
    """``cases`` as tasks for :func:`run_rows` (module docstring); ``conditions(case)`` gives
    a case's :class:`~flatloops.scenarios.Conditions` (rate and delay), or raises for a case
    that cannot start (it then goes in a task of its own kind, where it becomes an error row);
    ``size``: at most this many cases a task (default: :func:`copies_per_task`)."""
    from flatloops.systems import SYSTEMS

    by_key: dict[tuple, list[dict]] = defaultdict(list)
    cost: dict[tuple, float] = {}
    for case in cases:
        system = SYSTEMS.get(case["system"])
        try:
            c = conditions(case)
            rate, delay = c.rate or DEFAULT_RATE, c.delay
        except FlatloopsError:
            rate, delay = None, None
        key = (case["system"], case["controller"], rate, delay)
        by_key[key].append(case)
        length = system.duration if duration is None else duration
        steps = max(1, round(length * (rate or DEFAULT_RATE)))
        cost[key] = (steps, length * 1000.0 + steps)  # control steps; physics (1 ms) plus law
    tasks = []
    for key, members in by_key.items():
        steps, work = cost[key]
        most = copies_per_task(steps, SYSTEMS.get(key[0]).n)
        most = most if size is None else min(most, size)
        count = math.ceil(len(members) / most)
        even = math.ceil(len(members) / count)  # even tasks
        for start in range(0, len(members), even):
            tasks.append((work * min(even, len(members) - start), members[start:start + even]))
    tasks.sort(key=lambda task: -task[0])
    return [members for _, members in tasks]
