r"""The whole reference of a run, for controllers that plan: ``setup.reference``.

``setup.reference(t)`` is the reference :math:`(x_{13}^d, \dot x_{13}^d, \ddot x_{13}^d, ...)`
at any time ``t`` [s] in ``[0, setup.reference.duration]``: a
:class:`~flatloops.trajectories.Reference` of vectors (shape (n,)) for one time, of arrays
(shape (len(t), n)) for an array of times. It is analytic (the trajectory's own formulas, as
every sample a run uses), and **bitwise**
the sample ``step`` receives at each control instant: a time that is a control instant of the
run is answered from the run's own samples, any other time by the trajectory.

A controller gets it in its :class:`~flatloops.controllers.Setup` (``setup.reference``), so
that a model-predictive or feed-forward law can look ahead of ``t``; a law that ignores it
runs exactly as before.
"""

from __future__ import annotations

import math

import numpy as np

from flatloops.errors import InvalidParameter


class Preview:
    """The reference of one run at any time (module docstring).

    Args:
        sample: the trajectory's ``sample(t)`` for a 1-D array of times [s] (fields (len, n)).
        t: the run's control instants [s]; ``samples``: the run's samples at them (what ``step``
            receives), each field of shape (len(t), n).
        duration: the last time that may be asked for [s] (the run's end).
    """

    def __init__(self, sample, t: np.ndarray, samples, duration: float):
        self._sample, self._t, self._samples = sample, np.asarray(t, float), samples
        self._type = type(samples)
        self.duration = float(duration)  #: [s]
        self._rate = (len(self._t) - 1) / self._t[-1] if len(self._t) > 1 and self._t[-1] > 0 else 0.0

    def __call__(self, t):
        """The reference at ``t`` [s] (a number or a 1-D array) in ``[0, duration]``."""
        times = np.asarray(t, float)
        scalar = times.ndim == 0
        times = np.atleast_1d(times)
        if times.ndim != 1:
            raise InvalidParameter(f"setup.reference(t) takes a time or a 1-D array of times, got shape "
                                   f"{times.shape}")
        bad = ~((times >= 0.0) & (times <= self.duration))  # NaN is bad too
        if bad.any():
            raise InvalidParameter(f"setup.reference(t): t = {times[bad][0]!r} s is outside the run, "
                                   f"[0, {self.duration:g}] s")
        k = np.clip(np.rint(times * self._rate).astype(int), 0, len(self._t) - 1)
        at_instant = self._t[k] == times
        if at_instant.all():
            fields = [f[k] for f in self._samples]
        else:
            other = self._sample(times[~at_instant])
            fields = []
            for own, analytic in zip(self._samples, other, strict=True):
                out = np.empty((len(times), *own.shape[1:]))
                out[at_instant], out[~at_instant] = own[k[at_instant]], analytic
                fields.append(out)
        if scalar:
            fields = [f[0] for f in fields]
        return self._type(*fields)

    def __repr__(self) -> str:
        return f"Preview(duration={self.duration:g} s)"


def constant(start, duration: float = math.inf) -> Preview:
    """A preview that holds ``start`` (a reference sample of vectors) for all time (with zero
    derivatives, as given): the reference of a setup made outside any run (``Setup.of``)."""
    fields = [np.asarray(f, float)[None, :] for f in start]

    def sample(times):
        return type(start)(*(np.repeat(f, len(times), axis=0) for f in fields))

    return Preview(sample, np.zeros(1), type(start)(*fields), duration)
