"""A trajectory's samples, computed once per process for equal trajectories and instants.

The suite and the sweeps start many cases on one trajectory: a 10,000-run arm sweep samples
trajectory 3 at the same 2,001 instants 10,000 times (0.37 ms each, a sixth of a case's start:
its sines and cosines). :func:`sampled` returns the samples of an equal trajectory (same class,
equal attributes) at equal instants from a small cache of the latest ones, and samples only what
it has not seen. The cached arrays are read-only, shared by every case that asks for them (a
batch keeps one stack per distinct reference object anyway); they are the very arrays
``trajectory.sample(t)`` returned, so a run on them is bitwise the run on a fresh sample.

Only trajectories whose attributes are all numbers, strings, tuples of them or NumPy arrays are
cached (the task-space ones hold a Pinocchio model: they are sampled every time).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from flatloops.trajectories.base import Reference, Trajectory

#: the most references kept (each the samples of one trajectory at one run's instants: a 40-s
#: AUV run at 1 kHz holds 2.9 MB)
KEPT = 16
_cache: OrderedDict[tuple, Reference] = OrderedDict()


def sampled(trajectory: Trajectory, t: np.ndarray) -> Reference:
    """``trajectory.sample(t)``, shared with earlier calls on an equal trajectory at equal
    instants ``t`` [s] (module docstring); its arrays are read-only."""
    attributes = _key(vars(trajectory))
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
