r"""``flat-kf``: Rigatos' derivative-free nonlinear Kalman filter, the method's own companion: a
Kalman filter on the flat outputs' Brunovsky coordinates.

In flat coordinates the system is a chain of integrators per flat output :math:`y_i`,
:math:`z_1 = y`, :math:`z_2 = \dot y`, :math:`\dot z_2 = v`, with :math:`v = \ddot y` the flat
acceleration; the nonlinearity is all in :math:`v`, which the filter computes from the model, its
own estimate and the input commanded (G. Rigatos, "Derivative-free nonlinear Kalman filtering for
MIMO dynamical systems: application to multi-DOF robotic manipulators", Int. J. Advanced Robotic
Systems, 2011). The filter itself is then linear, with no Jacobian: one two-state filter per flat
output (:mod:`flatloops.estimators.axis_kalman`), the model's error a white acceleration noise.

- Rigid manipulators: :math:`y = q`, :math:`v = M^{-1}(u - C\dot q - G)` (Pinocchio's ABA on
  the estimate); the encoders read :math:`z_1`.
- AUV: :math:`y = (x, y, \psi)`, :math:`z_2 = R(\psi)\,\nu` (world-frame velocity and yaw rate),
  :math:`v = \dot R \nu + R \dot\nu` with :math:`\dot\nu = f + g u`; the fix reads the
  positions (its covariance's diagonal), the IMU :math:`\psi` and :math:`r` (its gyro bias taken
  as noise: this filter has no bias state), the DVL :math:`\nu` turned into the world by the
  estimate of :math:`\psi` at its time of validity: a reading of :math:`z_2`.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from flatloops.controllers.base import Parameter
from flatloops.estimators.axis_kalman import AxisKalman, history_length
from flatloops.estimators.base import ColumnsEstimator


class FlatKalman(ColumnsEstimator):
    """The derivative-free Kalman filter on the flat outputs (module docstring)."""

    name = "flat-kf"
    description = "Rigatos' derivative-free Kalman filter on the flat (Brunovsky) coordinates"
    systems = ("arm", "ur5", "panda", "auv")
    columns = True
    parameters = MappingProxyType({
        "accel_std": Parameter("rad/s^2 or m/s^2", "the flat acceleration model's error, standard deviation "
                               "per control period", 1.0),
    })

    def start(self, x13, x46):
        self.vehicle = self.setup.system.name == "auv"
        self.model = self.setup.model
        self.q = self.param("accel_std") ** 2
        length = history_length(self.sensors.values(), self.period)
        rate = self._flat_rate(x13, x46) if self.vehicle else x46
        self.kf = AxisKalman(x13, rate, 1e-6, 1e-4, length)
        self.r = {name: s.variance() for name, s in self.sensors.items()}

    # -- the flat coordinates ---------------------------------------------------------------
    @staticmethod
    def _flat_rate(x13, x46):
        """:math:`z_2 = R(\\psi)\\nu` of the AUV (rows)."""
        c, s = np.cos(x13[:, 2]), np.sin(x13[:, 2])
        u, v, r = x46[:, 0], x46[:, 1], x46[:, 2]
        return np.stack([c * u - s * v, s * u + c * v, r], axis=1)

    @staticmethod
    def _body_rate(x13, z2):
        c, s = np.cos(x13[:, 2]), np.sin(x13[:, 2])
        return np.stack([c * z2[:, 0] + s * z2[:, 1], -s * z2[:, 0] + c * z2[:, 1], z2[:, 2]], axis=1)

    def state(self):
        """The estimate ``(x13, x46)`` (rows) from the flat coordinates."""
        z1, z2 = self.kf.z1, self.kf.z2
        return (z1.copy(), self._body_rate(z1, z2)) if self.vehicle else (z1.copy(), z2.copy())

    def flat_acceleration(self, u: np.ndarray) -> np.ndarray:
        """:math:`v = \\ddot y` from the model at the estimate, under the inputs ``u`` (rows)."""
        x13, x46 = self.state()
        columns = np.ascontiguousarray(x13.T), np.ascontiguousarray(x46.T), np.ascontiguousarray(u.T)
        # Pinocchio's forward dynamics in one call for every copy, where the model has it
        forward = getattr(self.model, "forward_dynamics_columns", self.model.last_rate)
        nu_dot = forward(*columns).T
        if not self.vehicle:
            return nu_dot
        c, s = np.cos(x13[:, 2]), np.sin(x13[:, 2])
        uu, vv, r = x46[:, 0], x46[:, 1], x46[:, 2]
        du, dv = nu_dot[:, 0], nu_dot[:, 1]
        return np.stack([-s * r * uu - c * r * vv + c * du - s * dv,
                         c * r * uu - s * r * vv + s * du + c * dv, nu_dot[:, 2]], axis=1)

    # -- one instant -------------------------------------------------------------------------
    def rows(self, t, arrivals, u):
        k = self.step_of(t)
        kf = self.kf
        if k > 0:
            kf.predict(self.period, self.q, self.flat_acceleration(u))
        if self.vehicle:
            self._vehicle_readings(arrivals, k)
        else:
            a = arrivals["encoders"]
            use = a.arrived & a.valid
            if use.any():
                axes = np.arange(kf.z1.shape[1])
                ref = kf.reference(axes, a.step, k, False)
                kf.update(axes, use, a.value, self.r["encoders"], reference=ref)
        kf.keep(k)
        x13, x46 = self.state()
        return x13, x46, None

    def _vehicle_readings(self, arrivals, k):
        kf = self.kf
        imu = arrivals["imu"]
        use = imu.arrived & imu.valid
        if use.any():
            var = self.r["imu"] + np.asarray(self.sensors["imu"].bias or 0.0) ** 2
            kf.update([2], use, imu.value[:, :1], var[0], reference=kf.reference([2], imu.step, k, False),
                      wrap=True)
            kf.update([2], use, imu.value[:, 1:2], var[1], rate=True,
                      reference=kf.reference([2], imu.step, k, True))
        dvl = arrivals["dvl"]
        use = dvl.arrived & dvl.valid
        if use.any():
            psi = kf.reference([2], dvl.step, k, False)[:, 0]
            c, s = np.cos(psi), np.sin(psi)
            body = np.where(use[:, None], dvl.value, 0.0)
            world = np.stack([c * body[:, 0] - s * body[:, 1], s * body[:, 0] + c * body[:, 1]], axis=1)
            ref = kf.reference([0, 1], dvl.step, k, True)
            kf.update([0, 1], use, world, self.r["dvl"], rate=True, reference=ref,
                      late=np.where(use, k - dvl.step, 0))
        fix = arrivals["fix"]
        use = fix.arrived & fix.valid
        if use.any():
            sensor = self.sensors["fix"]
            ref = kf.reference([0, 1], fix.step, k, False)
            cov = sensor.covariance(ref[:, 0], ref[:, 1])
            var = np.stack([cov[:, 0, 0], cov[:, 1, 1]], axis=1)
            kf.update([0, 1], use, fix.value, var, reference=ref)
