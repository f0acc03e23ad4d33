r"""``filtered-difference``: the manipulators' velocity as Franka's robots make it, the difference
of consecutive encoder readings through a first-order low-pass filter.

With readings :math:`q_j` at times :math:`t_j`, the raw rate :math:`(q_j - q_{j-1}) / (t_j -
t_{j-1})` is filtered as libfranka filters (``franka::lowpassFilter``):
:math:`\dot q \leftarrow \alpha\,\text{raw} + (1 - \alpha)\,\dot q` with
:math:`\alpha = 2\pi h f_c / (2\pi h f_c + 1)`, h the readings' interval and :math:`f_c` the
cutoff (libfranka's default 100 Hz). The angles are the latest readings as they are.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from flatloops.controllers.base import Parameter
from flatloops.estimators.base import ColumnsEstimator

MANIPULATORS = ("arm", "ur5", "panda", "flexarm", "flexarm-stiff")


class FilteredDifference(ColumnsEstimator):
    """Encoder differences, low-pass filtered (module docstring)."""

    name = "filtered-difference"
    description = "differentiate the encoders, first-order low-pass (libfranka's filter, 100 Hz)"
    systems = MANIPULATORS
    columns = True
    parameters = MappingProxyType({
        "cutoff": Parameter("Hz", "the low-pass filter's cutoff frequency", 100.0),
    })

    def start(self, x13, x46):
        self.q, self.dq = x13.copy(), x46.copy()
        self.last = np.full(self.copies, np.nan)  # time of the last reading per copy
        self.cutoff = self.param("cutoff")

    def rows(self, t, arrivals, u):
        a = arrivals["encoders"]
        use = a.arrived & a.valid
        if use.any():
            h = a.time - self.last
            first = ~np.isfinite(h)
            h = np.where(first | ~use, 1.0, h)
            raw = (np.where(use[:, None], a.value, self.q) - self.q) / h[:, None]
            w = 2 * np.pi * h * self.cutoff
            alpha = (w / (w + 1.0))[:, None]
            on = (use & ~first)[:, None]
            self.dq = np.where(on, alpha * raw + (1.0 - alpha) * self.dq, self.dq)
            self.q = np.where(use[:, None], a.value, self.q)
            self.last = np.where(use, a.time, self.last)
        return self.q.copy(), self.dq.copy(), None
