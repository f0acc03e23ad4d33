r"""What a controller costs: the time of every call of its ``step``, and a row's summary of it.

The runner times each call of the controller's ``step`` (nothing else: not the measurement, the
physics or the records) with two clocks, read nested so that CPU <= wall:

- **wall**: :func:`time.perf_counter`, the elapsed time of the call [s];
- **CPU**: :func:`time.thread_time`, the CPU time of the calling thread during the call [s]
  (work a controller hands to threads of its own shows in the wall time only).

In a batch (:mod:`flatloops.runner.batch`) a vectorised law (``columns = True``) is called once for all
copies: each copy is then given the call's time divided by the copies it served, and the row
says ``amortised: true`` (a single run of that law costs more per step than its amortised
share). A law batched copy by copy is timed copy by copy, as in a single run.

A controller that solves an optimisation problem may say how each solve went: the
``solver`` field of its :class:`~flatloops.controllers.base.ControlOutput`, a
:class:`SolverReport` (iterations and a status word). The row then counts them.

A row's ``compute`` (:func:`summary`): every time in seconds; the control ``period``, the
number of timed ``steps``, the first step apart (``first_wall``, ``first_cpu``: it holds a
planner's cold start), the median, 99th percentile and maximum over the others
(``wall_median``, ``wall_p99``, ``wall_max``, ``cpu_...``), the fraction of those over the
control period (``over_period``), ``amortised``, and ``solver`` where the controller reported
its solves (``iterations_median``, ``iterations_max``, ``iterations_total``, ``status``: counts
by word). A controller is taken to be **real-time feasible** at its rate on the machine that ran
it when the 99th percentile of its wall time per step is within the period (:func:`real_time`).
These fields differ between two runs of the same case (:data:`TIMING_FIELDS`): they are never
part of a bitwise comparison.
"""

from __future__ import annotations

from collections import Counter
from typing import NamedTuple

import numpy as np

#: the fields of a row that are measurements of this machine, not results of the case: two runs
#: of one case (single or batched) agree bitwise in every other field
TIMING_FIELDS = ("wall_time", "compute")


class SolverReport(NamedTuple):
    """How one solve of an optimising controller went (optional, in ``ControlOutput.solver``).

    Attributes:
        iterations: iterations the solver took at this step (>= 0).
        status: one word, the solver's own (``"converged"``, ``"max_iter"``, ...).
    """

    iterations: int
    status: str


def without_timing(row: dict) -> dict:
    """``row`` without its :data:`TIMING_FIELDS` (what two runs of one case share bitwise)."""
    return {k: v for k, v in row.items() if k not in TIMING_FIELDS}


class ComputeLog:
    """The step times of one run (or of every copy of a batch: ``copies`` rows).

    Attributes:
        cpu, wall: (steps,) or (copies, steps) seconds per control step, NaN where not timed.
        iterations: like ``cpu``, the solver iterations where the controller reported them.
        statuses: per copy, a Counter of the solver's status words.
        amortised: per copy, whether any of its times is a share of a vectorised call.
    """

    def __init__(self, size: int, copies: int | None = None):
        shape = (size,) if copies is None else (copies, size)
        self.cpu, self.wall, self.iterations = (np.full(shape, np.nan) for _ in range(3))
        self.statuses = [Counter() for _ in range(1 if copies is None else copies)]
        self.amortised = np.zeros(1 if copies is None else copies, bool)
        self.copies = copies
        # a batch's instants where one call served every copy: one value each (cheaper to write)
        self._all_wall, self._all_cpu = (np.full(size, np.nan) for _ in range(2)) if copies else (None, None)
        self._shared: dict[tuple, StepTimes] = {}  # of(): the copies timed only by the shared calls
        self._every_amortised = False  # share(): every copy's amortised is set

    def share(self, k: int, copies: np.ndarray, wall: float, cpu: float) -> None:
        """At instant ``k`` of a batch, ``copies`` (copy numbers) each took ``wall`` and ``cpu``
        seconds: their shares of one vectorised call (``amortised``)."""
        if len(copies) == self.copies:
            self._all_wall[k], self._all_cpu[k] = wall, cpu
            if not self._every_amortised:  # once: every copy's times are shares from now on
                self.amortised[:] = self._every_amortised = True
        else:
            self.wall[copies, k], self.cpu[copies, k] = wall, cpu
            self.amortised[copies] = True

    def solved(self, k, report, copy: int | None = None) -> None:
        """Record a :class:`SolverReport` at instant ``k`` (of copy ``copy`` in a batch)."""
        iterations, status = report
        if copy is None:
            self.iterations[k] = iterations
            self.statuses[0][str(status)] += 1
        else:
            self.iterations[copy, k] = iterations
            self.statuses[copy][str(status)] += 1

    def of(self, copy: int, samples: int) -> StepTimes:
        """Copy ``copy``'s first ``samples`` times (a batch's log). The copies whose every time
        is a share of calls that served them all get one object (read-only arrays), whose
        :func:`summary` is then computed once for all of them."""
        s = slice(0, samples)
        alone = (self.wall[copy, s], self.cpu[copy, s], self.iterations[copy, s])
        if not self.statuses[copy] and all(np.isnan(a).all() for a in alone):
            key = (samples, bool(self.amortised[copy]))
            if key not in self._shared:
                arrays = self._all_cpu[s].copy(), self._all_wall[s].copy(), self.iterations[copy, s].copy()
                for a in arrays:
                    a.setflags(write=False)
                self._shared[key] = StepTimes(*arrays, {}, key[1])
            return self._shared[key]
        cpu, wall = self.cpu[copy, s].copy(), self.wall[copy, s].copy()
        shared = ~np.isnan(self._all_wall[s])
        if shared.any():
            wall[shared], cpu[shared] = self._all_wall[s][shared], self._all_cpu[s][shared]
        return StepTimes(cpu, wall, self.iterations[copy, s].copy(), dict(self.statuses[copy]),
                         bool(self.amortised[copy]))

    def single(self, samples: int) -> StepTimes:
        """The first ``samples`` times of a single run's log."""
        s = slice(0, samples)
        return StepTimes(self.cpu[s], self.wall[s], self.iterations[s], dict(self.statuses[0]),
                         bool(self.amortised[0]))


class StepTimes(NamedTuple):
    """A run's step times (``Run.compute``): arrays of the run's length, seconds."""

    cpu: np.ndarray
    wall: np.ndarray
    iterations: np.ndarray
    statuses: dict
    amortised: bool


#: the last :func:`summary`: (times, period, result); the copies of a batch that
#: :meth:`ComputeLog.of` gave one object share it
_last: list = [None, None, None]


def summary(times: StepTimes | None, period: float) -> dict | None:
    """The row's ``compute`` of a run's step times at control ``period`` [s] (module
    docstring); None when the run has no times (no step ran, or an environment's run)."""
    if times is None:
        return None
    if times is _last[0] and period == _last[1]:
        return _copy(_last[2])
    out = _summary(times, period)
    _last[:] = times, period, out
    return _copy(out)


def _copy(out: dict | None) -> dict | None:
    if out is None:
        return None
    copied = {**out}
    if "solver" in out:
        copied["solver"] = {**out["solver"], "status": dict(out["solver"]["status"])}
    return copied


def _summary(times: StepTimes, period: float) -> dict | None:
    wall, cpu = times.wall, times.cpu
    timed = np.isfinite(wall)
    if not timed.any():
        return None
    first = int(np.argmax(timed))
    rest_wall, rest_cpu = wall[first + 1:][timed[first + 1:]], cpu[first + 1:][timed[first + 1:]]
    out = {"period": float(period), "steps": int(timed.sum()), "first_wall": float(wall[first]),
           "first_cpu": float(cpu[first])}
    for clock, values in (("wall", rest_wall), ("cpu", rest_cpu)):
        some = len(values) > 0
        out[f"{clock}_median"] = float(np.median(values)) if some else None
        out[f"{clock}_p99"] = float(np.percentile(values, 99)) if some else None
        out[f"{clock}_max"] = float(values.max()) if some else None
    out["over_period"] = float(np.mean(rest_wall > period)) if len(rest_wall) else None
    out["amortised"] = bool(times.amortised)
    iterations = times.iterations[np.isfinite(times.iterations)]
    if len(iterations) or times.statuses:
        out["solver"] = {
            "iterations_median": float(np.median(iterations)) if len(iterations) else None,
            "iterations_max": int(iterations.max()) if len(iterations) else None,
            "iterations_total": int(iterations.sum()),
            "status": dict(sorted(times.statuses.items())),
        }
    return out


def real_time(compute: dict | None) -> bool | None:
    """Whether a run's controller kept up with its rate on the machine that ran it: the 99th
    percentile of its wall time per step (the first apart) within the control period; None when
    the run has no such figure."""
    if not compute or compute.get("wall_p99") is None:
        return None
    return compute["wall_p99"] <= compute["period"]


def step_times(compute: dict) -> str:
    """``compute``'s wall times as one line, in microseconds: ``median / p99 / max (first F;
    N % over the period)`` (a batched vectorised law's marked ``amortised``)."""
    us = {k: compute[k] * 1e6 for k in ("wall_median", "wall_p99", "wall_max", "first_wall")}
    text = (f"{us['wall_median']:.3g} / {us['wall_p99']:.3g} / {us['wall_max']:.3g} "
            f"(first {us['first_wall']:.3g}; {100 * compute['over_period']:.3g} % over the period)")
    return text + (", amortised" if compute.get("amortised") else "")
