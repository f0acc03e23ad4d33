r"""``joint-kf``: a Kalman filter on each joint, on its encoder alone (no model): the
two-integrator chain of :mod:`flatloops.estimators.axis_kalman` with no known acceleration, the
acceleration a white noise of standard deviation ``accel_std`` per control period, the encoder's
variance its quantization's :math:`\Delta^2 / 12` plus its noise's.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from flatloops.controllers.base import Parameter
from flatloops.estimators.axis_kalman import AxisKalman, history_length
from flatloops.estimators.base import ColumnsEstimator
from flatloops.estimators.difference import MANIPULATORS


class JointKalman(ColumnsEstimator):
    """A Kalman filter per joint on its encoder (module docstring)."""

    name = "joint-kf"
    description = "a Kalman filter on each joint's encoder (white acceleration, no model)"
    systems = MANIPULATORS
    columns = True
    parameters = MappingProxyType({
        "accel_std": Parameter("rad/s^2", "the acceleration's standard deviation per control period", 50.0),
    })

    def start(self, x13, x46):
        sensor = self.sensors["encoders"]
        self.r = sensor.variance()
        self.q = self.param("accel_std") ** 2
        self.kf = AxisKalman(x13, x46, self.r, 1e-4, history_length(self.sensors.values(), self.period))

    def rows(self, t, arrivals, u):
        k = self.step_of(t)
        if k > 0:
            self.kf.predict(self.period, self.q)
        a = arrivals["encoders"]
        use = a.arrived & a.valid
        if use.any():
            axes = np.arange(self.kf.z1.shape[1])
            self.kf.update(axes, use, a.value, self.r, reference=self.kf.reference(axes, a.step, k, False))
        self.kf.keep(k)
        return self.kf.z1.copy(), self.kf.z2.copy(), self.kf.covariance()
