"""A trajectory's samples, computed once for equal trajectories and instants while cases are
started in batches.

The suite and the sweeps start many cases on one trajectory: a 10,000-run arm sweep samples
trajectory 3 at the same 2,001 instants 10,000 times (0.37 ms each, a sixth of a case's start:
its sines and cosines). Inside :func:`sharing` (the batched rows' starts,
:func:`flatloops.runner.batch_rows.run_rows`), :func:`sampled` returns the samples of an equal
trajectory (same class, equal attributes of its own and of its class) at equal instants from a
small cache of the latest ones, and samples only what it has not seen; outside it, it samples.
The cached arrays are read-only, shared by every case that asks for them (a batch keeps one
stack per distinct reference object anyway); they are the very arrays ``trajectory.sample(t)``
returned, so a run on them is bitwise the run on a fresh sample. The cache lives for one
``sharing`` block: a trajectory class changed between two calls (a test patching a class
constant) is sampled anew.

Only trajectories whose attributes are all numbers, strings, tuples of them or NumPy arrays are
cached (one that holds a Pinocchio model, as the UR5's task-space circle, is sampled every time).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from flatloops.trajectories.base import Reference, Trajectory

#: the most references kept (each the samples of one trajectory at one run's instants: a 40-s
#: AUV run at 1 kHz holds 2.9 MB)
KEPT = 16
_cache: OrderedDict[tuple, Reference] | None = None  # None: outside sharing(), no cache


@contextmanager
def sharing() -> Iterator[None]:
    """Within this block :func:`sampled` shares equal references (module docstring); the cache
    is dropped when the outermost block ends."""
    global _cache
    if _cache is not None:  # nested: the outer block's cache
        yield
        return
    _cache = OrderedDict()
    try:
        yield
    finally:
        _cache = None


def sampled(trajectory: Trajectory, t: np.ndarray) -> Reference:
    """``trajectory.sample(t)``, within :func:`sharing` shared with earlier calls on an equal
    trajectory at equal instants ``t`` [s] (module docstring; its arrays are then read-only)."""
    attributes = None if _cache is None else _key(_attributes(trajectory))
    if attributes is None:
        return trajectory.sample(t)
    t = np.asarray(t, float)
    key = (type(trajectory), attributes, t.shape, t.tobytes())
    reference = _cache.get(key)
    if reference is None:
        reference = trajectory.sample(t)
        for field in reference:
            field.flags.writeable = False
        _cache[key] = reference
        if len(_cache) > KEPT:
            _cache.popitem(last=False)
    else:
        _cache.move_to_end(key)
    return reference


def _attributes(trajectory: Trajectory) -> dict:
    """The trajectory's data attributes, its own and its classes' public ones (not methods; a
    class's ``_`` names are its machinery, as ``ABC``'s ``_abc_impl``)."""
    out = {}
    for cls in reversed(type(trajectory).__mro__[:-1]):  # the nearest class last: it wins
        out.update({k: v for k, v in vars(cls).items() if not k.startswith("_")
                    and not callable(v) and not isinstance(v, (property, staticmethod, classmethod))})
    out.update(vars(trajectory))
    return out


def _key(value):
    """A hashable form of ``value`` that equals another's exactly when the values are equal,
    or None where it has no such form here."""
    if isinstance(value, dict):
        items = []
        for name in sorted(value):
            part = _key(value[name])
            if part is None:
                return None
            items.append((name, part))
        return tuple(items)
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            return None
        return ("array", value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, (tuple, list)):
        parts = tuple(_key(v) for v in value)
        return None if any(p is None for p in parts) else (type(value).__name__, parts)
    if isinstance(value, (float, np.floating)):  # by its bits: -0.0 and 0.0 differ, NaN equals itself
        return ("float", np.float64(value).tobytes())
    if isinstance(value, (bool, int, str, np.integer)) or value is None:
        return (type(value).__name__, value)
    return None
