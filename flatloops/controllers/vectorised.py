r"""The vectorised batch of a law: many copies in one call of ``step`` (flatness,
backstepping, ctc, pd, smc, flatness-i, flatness-dob and adaptive, on every system they support).

The laws are written for one run's vectors; their models accept the same vectors as columns,
shape (n, copies) (:mod:`flatloops.method.columns`), so a batch is one prototype controller whose
``step`` is called once with every copy's measurement as a column and every per-copy value
stacked the same way: per copy the very operations of a single run, so the batch is bitwise
equal to calling each copy in turn (tested on every system and scenario).

:meth:`Controller.batch <flatloops.controllers.base.Controller.batch>` gives this batch to a
class that opts in with ``columns = True`` in its own body (not inherited: a subclass that
changes ``step`` is looped, :class:`LoopedBatch`, until it says its
``step`` takes columns too) and names what differs between copies:

- ``column_constants``: attributes fixed for a run (``k0``, the actuator limits, PD's inertia
  ``m0``; the successive loops' stage gains always), stacked once;
- ``column_state``: attributes the law updates (an integral, an observer's estimates, dotted
  for an attribute of an attribute), kept stacked in the prototype while the batch runs and
  written back into each copy's controller by :meth:`ColumnBatch.sync`, so that the copies'
  own objects can take over at any instant (when a copy ends and the batch is rebuilt, or to
  find the copy whose step raised: a ``step`` must therefore update its state only after
  everything that can raise, as the built-ins do).

Vectors and numbers stack along a trailing copies axis, matrices (``m0``) along a leading one
(what :func:`flatloops.method.columns.matvec` takes).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from types import SimpleNamespace

import numpy as np

from flatloops.controllers.output import ControlOutput, as_output
from flatloops.errors import FlatloopsError
from flatloops.trajectories.base import Reference


class ColumnsMismatch(FlatloopsError, TypeError):
    """A class that declares ``columns = True`` whose step does not work on columns (it raised,
    or returned the wrong shape, where each copy's own step did not): a bug of its columns form,
    reported rather than hidden behind the copy-by-copy fallback."""


def takes_columns(controllers: Sequence) -> bool:
    """Whether ``controllers`` (one class) can run as one vectorised call: the class declares
    ``columns`` itself and every copy's model takes columns, of one type and with equal
    parameters (the nominal model is the same for every scenario)."""
    cls = type(controllers[0])
    if not cls.__dict__.get("columns", False) or any(type(c) is not cls for c in controllers):
        return False
    model = getattr(controllers[0], "model", None)
    if model is None:  # a law without a model: its step alone decides
        return True
    return getattr(model, "columns", False) and all(c.model.same_as(model) for c in controllers)


class LoopedBatch:
    """The fallback batch: ``step`` calls every copy's own ``step`` and stacks the results.

    Args:
        controllers: one controller per copy.
    """

    def __init__(self, controllers: Sequence):
        self.controllers = list(controllers)

    def step(self, t: float, x13: np.ndarray, x46: np.ndarray, ref: Reference) -> ControlOutput:
        """Inputs for all copies: ``x13``, ``x46`` and each field of ``ref`` have shape
        (copies, n); the outputs are stacked along the first axis (a diagnostic is None when
        a copy did not give it)."""
        outs = [as_output(c.step(t, x13[i], x46[i], Reference(ref.p[i], ref.v[i], ref.a[i])))
                for i, c in enumerate(self.controllers)]

        def stack(field):
            values = [getattr(o, field) for o in outs]
            return None if any(v is None for v in values) else np.array(values, dtype=float)

        estimates = None
        if all(o.estimates is not None for o in outs):
            estimates = {k: np.array([o.estimates[k] for o in outs], dtype=float) for k in outs[0].estimates}
        return ControlOutput(stack("u"), stack("x46_star"), stack("x46_star_dot"), stack("lyapunov"),
                             estimates)


def batch_of(controllers: Sequence):
    """A :class:`ColumnBatch` of ``controllers`` where they take columns, else a looped batch."""
    return ColumnBatch(controllers) if takes_columns(controllers) else LoopedBatch(controllers)


def _get(obj, path: str):
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def _set(obj, path: str, value) -> None:
    *parents, name = path.split(".")
    for parent in parents:
        obj = getattr(obj, parent)
    setattr(obj, name, value)


def _stack(values: list):
    if any(v is None for v in values):
        if not all(v is None for v in values):
            raise ValueError("some copies have a value where others have None")
        return None
    first = np.asarray(values[0])
    return np.stack(values, axis=0 if first.ndim == 2 else -1)


class ColumnBatch:
    """One prototype controller whose per-copy values are stacked as columns (module
    docstring).

    Args:
        controllers: one per copy, all of one class that declares ``columns``.
    """

    def __init__(self, controllers: Sequence):
        first = controllers[0]
        self.controllers = list(controllers)
        proto = copy.copy(first)
        for path in {p.split(".")[0] for p in first.column_state if "." in p}:
            setattr(proto, path, copy.copy(getattr(first, path)))  # its own sub-objects
        stack = lambda values: np.stack(values, axis=-1)  # noqa: E731
        if hasattr(first, "stage_gains"):  # the successive loops' gains
            proto.stage_gains = [stack([c.stage_gains[s] for c in controllers])
                                 for s in range(len(first.stage_gains))]
            proto._k1 = stack([c._k1 for c in controllers])
            proto.gains = SimpleNamespace(k1=stack([c.gains.k1 for c in controllers]),
                                          k2=stack([c.gains.k2 for c in controllers]))
        for path in (*first.column_constants, *first.column_state):
            _set(proto, path, _stack([_get(c, path) for c in controllers]))
        model = getattr(first, "model", None)
        if hasattr(model, "columns_of"):  # a model with per-copy constants of its own (the ROV's limits)
            proto.model = model.columns_of([c.model for c in controllers])
        self.proto = proto

    @property
    def report_estimates(self) -> bool:
        """Whether the caller keeps the estimates (the prototype's
        :attr:`~flatloops.controllers.Controller.report_estimates`, True where its class has
        none; False: every output's ``estimates`` is None)."""
        return getattr(self.proto, "report_estimates", True)

    @report_estimates.setter
    def report_estimates(self, keep: bool) -> None:
        self.proto.report_estimates = bool(keep)

    def step(self, t, x13: np.ndarray, x46: np.ndarray, ref: Reference) -> ControlOutput:
        """Inputs of all copies; arguments and results one row per copy (the batch
        interface of :class:`LoopedBatch`)."""
        out = self.proto.step(t, x13.T, x46.T, type(ref)(*(f.T for f in ref)))
        out = as_output(out)  # a bare array is the input alone
        u, star, star_dot, v, estimates = out.u, out.x46_star, out.x46_star_dot, out.lyapunov, out.estimates
        copies = x13.shape[0]
        if u.ndim != 2 or u.shape[1] != copies:
            raise ColumnsMismatch(f"its columns step returned an input of shape {u.shape}; with "
                                  f"{copies} copies it must be (n, {copies})")
        if estimates is not None and self.report_estimates:
            estimates = {name: np.moveaxis(np.asarray(value), -1, 0) for name, value in estimates.items()}
        else:
            estimates = None
        return ControlOutput(u.T, None if star is None else star.T, None if star_dot is None else star_dot.T,
                             v, estimates)

    def rows_step(self):
        """The prototype's step on the episode's rows, ``(x13, x46, p, v, a) -> (u, x46*, V)``
        (a stateless law whose model gives one: ``flatness`` on the manipulators), or None:
        a batch then calls it while every copy runs plainly, skipping the columns round trip."""
        if self.controllers[0].column_state:
            return None
        make = getattr(self.proto, "rows_step", None)
        return None if make is None else make()

    def sync(self) -> None:
        """Write the stacked state back into each copy's own controller."""
        for path in self.controllers[0].column_state:
            value = _get(self.proto, path)
            for j, c in enumerate(self.controllers):
                _set(c, path, None if value is None else np.array(value[..., j]))
