"""The row: what one finished case leaves in a results file.

A *case* is ``{"system", "controller", "scenario", "trajectory", "seed"}`` (``scenario`` joins
composed scenarios with ``+``; a case under ``sensing`` adds its ``estimator``;
``controller`` is the label of the controller, e.g. ``flatness``
or ``mypkg.ctrl:MyController``; a sweep's case adds its ``point``). A *row* is the case plus
``status`` (``ok``, ``diverged``, ``failed``: the controller raised, ``stopped``: the machine
stopped it at a velocity limit, ``timeout``: past its wall-time limit, ``interrupted``,
``error``: it could not start, ``crashed``: it killed its process),
``metrics`` (the :class:`~flatloops.runner.metrics.Metrics` as a dict, non-finite numbers as None;
None when the run could not start or its process was lost), ``failure`` (the reason, or None),
``wall_time`` [s], ``compute`` (what the controller's steps cost,
:func:`flatloops.util.compute_time.summary`; None when no step ran) and ``provenance`` (the
versions that made it, :mod:`flatloops.util.provenance`). ``wall_time`` and ``compute`` are
measurements of the machine (:data:`~flatloops.util.compute_time.TIMING_FIELDS`); every other
field of a row is the same, bitwise, however and wherever the case is run.
"""

from __future__ import annotations

import time
from pathlib import Path

from flatloops.errors import FlatloopsError
from flatloops.runner.case import record_case
from flatloops.runner.watch import WATCH
from flatloops.util.compute_time import summary as compute_summary
from flatloops.util.io import file_stem, finite_or_none
from flatloops.util.provenance import provenance


def case_key(case: dict) -> str:
    """``system/controller/scenario/trajectory/seed``: a case's identity in a results file (a
    sweep case adds its point, ``.../k1=5,payload_mass=0.1``)."""
    key = f"{case['system']}/{case['controller']}/{case['scenario']}/{case['trajectory']}/{case['seed']}"
    if "estimator" in case:  # under sensing (no other case names one: their keys are as before)
        key += f"/estimator={case['estimator']}"
    if "point" in case:
        key += "/" + point_key(case["point"])
    return key


def point_key(point: dict) -> str:
    """``k1=5,payload_mass=0.1``: a point's part of its case key."""
    return ",".join(f"{name}={point[name]:.12g}" for name in sorted(point))


def row_from(case: dict, run, record_dir: str | Path | None = None) -> dict:
    """The row of ``case`` from ``run()`` (which returns a :class:`~flatloops.runner.case.CaseResult`),
    timed, written as a recording into ``record_dir`` if given; a run that cannot start
    (:class:`~flatloops.errors.FlatloopsError`) is a row with status ``error`` and the reason."""
    started = time.perf_counter()
    try:
        with WATCH.running():  # this process's limit per run, if any (flatloops.runner.watch)
            result = run()
    except FlatloopsError as exc:
        return error_row(case, exc, time.perf_counter() - started)
    return result_row(case, result, time.perf_counter() - started, record_dir)


def error_row(case: dict, exc: Exception, wall_time: float) -> dict:
    """The row of a case that could not start."""
    return dict(case, status="error", metrics=None, failure=str(exc), wall_time=wall_time,
                compute=None, provenance=provenance())


def lost_row(case: dict, how: str, t: float | None, wall_time: float, limit: float | None,
             exitcode: int | None = None) -> dict:
    """The row of a case whose process was lost (:mod:`flatloops.runner.pool`): ``how`` is
    "timeout" (killed past its wall-time limit of ``limit`` [s]: its controller did not return
    from a call) or "crashed" (its process died with ``exitcode``: negative, a signal); ``t``
    the simulated time it had reached [s] (None: unknown)."""
    at = "at an unknown time (no progress report)" if t is None else f"at t = {t:.4f} s"
    if how == "timeout":
        failure = (f"run timed out {at}: it did not return within its wall-time limit of "
                   f"{limit:g} s and its worker was stopped")
    else:
        failure = f"the run's process died {at}: {exit_words(exitcode)}"
    return dict(case, status=how, metrics=None, failure=failure, wall_time=wall_time, compute=None,
                provenance=provenance())


def exit_words(exitcode: int | None) -> str:
    """``exit code 7``, ``killed by signal 11 (SIGSEGV)``: how a process ended."""
    if exitcode is None:
        return "its exit code is not reported"
    if exitcode < 0:
        import signal

        try:
            name = f" ({signal.Signals(-exitcode).name})"
        except ValueError:
            name = ""
        return f"killed by signal {-exitcode}{name}"
    return f"exit code {exitcode}"


def result_row(case: dict, result, wall_time: float, record_dir: str | Path | None = None) -> dict:
    """The row of ``case`` from its :class:`~flatloops.runner.case.CaseResult`, recorded into
    ``record_dir`` if given."""
    row = dict(case, status=result.run.status, metrics=result.metrics.as_dict(),
               failure=str(result.run.failure) if result.run.failure else None, wall_time=wall_time,
               compute=compute_summary(result.run.compute, result.run.period), provenance=provenance())
    if record_dir is not None:
        record_case(result, Path(record_dir) / (file_stem(case_key(case)) + ".rrd"))
    return finite_or_none(row)
