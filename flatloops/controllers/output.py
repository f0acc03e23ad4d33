"""What a controller's step returns (:class:`ControlOutput`), and :func:`as_output`, which reads a
bare input array as one."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flatloops.util.compute_time import SolverReport


class ControlOutput(NamedTuple):
    r"""What :meth:`Controller.step` returns: the input and optional diagnostics.

    Attributes:
        u: the control input, shape (n,) [N m or N], finite.
        x46_star: the virtual control :math:`x_{46}^*` (the setpoint of stage 2), or None.
        x46_star_dot: its time derivative :math:`\dot x_{46}^*`, or None.
        lyapunov: a Lyapunov value V >= 0 of the controller's own, or None.
        estimates: the controller's internal estimates by name (a disturbance, parameters),
            arrays of a fixed shape per name, or None; they go into the recording beside the
            truth the scenario injected, where it has one.
        solver: how this step's optimisation went, for controllers that solve one (a
            :class:`~flatloops.util.compute_time.SolverReport`: iterations, status), or None; the
            row's ``compute`` counts them.
    """

    u: np.ndarray
    x46_star: np.ndarray | None = None
    x46_star_dot: np.ndarray | None = None
    lyapunov: float | None = None
    estimates: dict[str, np.ndarray] | None = None
    solver: SolverReport | None = None


def as_output(out) -> ControlOutput:
    """``out`` as a :class:`ControlOutput` (a bare array is the input alone)."""
    if type(out) is ControlOutput:
        return out
    if isinstance(out, ControlOutput):  # a subclass
        return ControlOutput(*out)
    return ControlOutput(np.asarray(out, dtype=float))
