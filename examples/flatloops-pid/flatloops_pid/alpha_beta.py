r"""An alpha-beta filter on each joint's encoder, an outside estimator for flatloops.

At every control instant (period T) the angles are predicted with their rates,
:math:`\hat q^- = \hat q + T \dot{\hat q}`; a reading y corrects them with the residual
:math:`r = y - \hat q^-`: :math:`\hat q = \hat q^- + \alpha r`, :math:`\dot{\hat q} \mathrel{+}=
(\beta / h) r`, h the time since the last reading. The steady-state Kalman filter of a constant-
velocity model is such a filter (Kalata's gains); here alpha and beta are parameters.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from flatloops.controllers import Parameter
from flatloops.estimators import Estimator


def _fraction(value: float, setup) -> str | None:
    return None if 0 < value <= 1 else "in (0, 1]"


class AlphaBeta(Estimator):
    """An alpha-beta filter per joint on the encoders (module docstring)."""

    name = "alpha-beta"
    description = "an alpha-beta filter on each joint's encoder (example package flatloops-pid)"
    systems = ("arm", "ur5", "panda")
    parameters = MappingProxyType({
        "alpha": Parameter("", "the angle's correction gain", 0.5, _fraction),
        "beta": Parameter("", "the rate's correction gain", 0.1, _fraction),
    })

    def __init__(self, setup):
        super().__init__(setup)
        self.q, self.dq = (np.array(v, float) for v in setup.initial_state)
        self.alpha, self.beta = self.param("alpha"), self.param("beta")
        self.period = setup.control_period  # [s]
        self.last = 0.0  # the time of the last reading [s]

    def estimate(self, t, readings, u):
        if t > 0:
            self.q = self.q + self.period * self.dq
        for reading in readings["encoders"]:
            if not reading.valid:
                continue
            residual = reading.value - self.q
            h = max(reading.time - self.last, self.period)
            self.q = self.q + self.alpha * residual
            self.dq = self.dq + (self.beta / h) * residual
            self.last = reading.time
        return self.q.copy(), self.dq.copy()
