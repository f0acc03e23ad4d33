"""Exceptions of flatloops: one root, subclasses that are also the matching builtin.

The command line turns :class:`FlatloopsError` into one line on stderr (exit code 2 for bad
input, 3 for a run that failed); anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import numpy as np


class FlatloopsError(Exception):
    """Root of every error flatloops raises on purpose."""


class InvalidParameter(FlatloopsError, ValueError):
    """A value outside what is allowed: the message names it and says what is allowed."""


class UnknownName(FlatloopsError, KeyError):
    """A name that is not in a registry; the message lists the known ones."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class DuplicateName(FlatloopsError, KeyError):
    """A second registration under a name that is taken."""

    def __str__(self) -> str:
        return str(self.args[0])


class RunFailure(FlatloopsError, RuntimeError):
    """A run that ended before its time through a failure of its own (exit code 3).

    Attributes:
        t: simulation time of the first bad sample [s].
        x: the state at that sample (configuration then velocity).
        reason: what was wrong, in words.
    """

    what = "run failed"

    def __init__(self, t: float, x: np.ndarray, reason: str):
        self.t = float(t)
        self.x = np.array(x, dtype=float)
        self.reason = reason
        super().__init__(f"{self.what} at t = {self.t:.4f} s: {reason}")

    def __reduce__(self):  # picklable across processes
        return type(self), (self.t, self.x, self.reason)


class Divergence(RunFailure, ArithmeticError):
    """The closed loop blew up: a non-finite or runaway state or input."""

    what = "run diverged"


class LimitStop(RunFailure):
    """The machine stopped the run, as the real one does: a joint passed its velocity limit (the
    Panda's reflex, the UR5's protective stop; the ``actuators`` scenario)."""

    what = "robot stopped"


class RunTimeout(RunFailure):
    """The run passed its wall-time limit (``--timeout``) before its simulated time was over."""

    what = "run timed out"


class ControllerFailure(RunFailure):
    """The controller raised, or returned an input of the wrong shape, during a run."""

    what = "controller failed"


class ControllerCrash(RunFailure):
    """The controller's own process died during a run (a controller in another process,
    :mod:`flatloops.controllers.remote`): the run's status is ``crashed``."""

    what = "controller crashed"


class ControllerLost(FlatloopsError, RuntimeError):
    """A controller in another process stopped answering: ``how`` is ``"crashed"`` (its process
    died, or the connection broke) or ``"timeout"`` (no reply within its time). Raised by its
    ``step``; the runner ends the run as ``crashed`` or ``timeout`` (not ``failed``)."""

    def __init__(self, how: str, why: str):
        self.how = how
        super().__init__(why)

    def __reduce__(self):
        return type(self), (self.how, str(self))

