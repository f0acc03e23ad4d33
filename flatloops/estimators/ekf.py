r"""``ekf``: the vehicles' extended Kalman filter, fusing the IMU, the DVL, the depth sensor and
the acoustic fix with the vehicle's model and the commanded thrusts as its prediction.

State :math:`s = (x_{13}, x_{46}, b)`: pose, body velocity and the gyro biases (one per rate the
IMU reads). Prediction, every control instant, through the gaps between readings:
:math:`s_{k+1} = s_k + T\,F(s_k, u_k)` with :math:`F = (R(x_{13})\,x_{46},\; f(x) + g(x)\,u,\;
0)` from the nominal model (:meth:`~flatloops.models.base.TriangularModel.last_rate`, the thrusts
through the thrust matrix on the ROV), :math:`P \leftarrow A P A^T + Q T`, A = I + T dF/ds by
central differences of the unforced part (the input's term does not depend on the state on either
vehicle; one vectorised call of the model for every copy and direction), Q diagonal:
``process_noise`` times the densities of :data:`DENSITIES`.

Update, for each reading as it arrives: linear in s (each sensor reads entries of s, the IMU's
rates plus their biases), angles' innovations taken in (-pi, pi], the readings' variance their
noise's plus their quantization's, the acoustic fix's covariance its range and bearing errors at
the estimated position; Joseph's form for P. A late reading (the DVL's 0.19 s) is compared with the
estimate at its time of validity (:class:`~flatloops.estimators.axis_kalman.History`), the
correction applied now with the current gain, the reading's variance increased by the process
noise of the time since (:math:`R + \Delta t\, H Q H^T`: what it says of the state now is that
much less certain). Invalid readings (the DVL's dropouts) are skipped.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from flatloops.controllers.base import Parameter
from flatloops.estimators.axis_kalman import History, history_length
from flatloops.estimators.base import ColumnsEstimator

#: process noise densities per second: pose [m^2/s, rad^2/s], body velocity [(m/s^2)^2 s,
#: (rad/s^2)^2 s], gyro bias [(rad/s)^2/s]
DENSITIES = {"pose": 1e-8, "velocity": 1e-3, "bias": 1e-10}
#: the initial covariance's diagonal: pose, velocity (the run's start is known)
INITIAL = {"pose": 1e-6, "velocity": 1e-6}


class VehicleEKF(ColumnsEstimator):
    """The extended Kalman filter of the AUV and the ROV (module docstring)."""

    name = "ekf"
    description = "an EKF fusing IMU, DVL, depth and acoustic fix with the vehicle's model and thrusts"
    systems = ("auv", "rov")
    columns = True
    parameters = MappingProxyType({
        "process_noise": Parameter("", "a factor on the process noise densities (DENSITIES)", 1.0),
    })

    def start(self, x13, x46):
        self.model = self.setup.model
        c, n = x13.shape
        self.n = n
        self.biases = []  # (sensor, entry, state index) of each gyro bias
        index = 2 * n
        for sensor in self.sensors.values():
            for j, b in enumerate(sensor.bias or ()):
                if b > 0:
                    self.biases.append((sensor.name, j, index))
                    index += 1
        nx = self.nx = index
        self.s = np.concatenate([x13, x46, np.zeros((c, nx - 2 * n))], axis=1)
        p0 = np.concatenate([np.full(n, INITIAL["pose"]), np.full(n, INITIAL["velocity"]),
                             [self.sensors[name].bias[j] ** 2 for name, j, _ in self.biases]])
        self.P = np.broadcast_to(np.diag(p0), (c, nx, nx)).copy()
        scale = self.param("process_noise")
        densities = [np.full(n, DENSITIES["pose"]), np.full(n, DENSITIES["velocity"]),
                     np.full(nx - 2 * n, DENSITIES["bias"])]
        self.Q = scale * np.diag(np.concatenate(densities))
        self.H, self.angles = {}, {}
        for sensor in self.sensors.values():
            h = np.zeros((len(sensor.reads), nx))
            h[np.arange(len(sensor.reads)), sensor.reads] = 1.0
            for name, j, i in self.biases:
                if name == sensor.name:
                    h[j, i] = 1.0
            self.H[sensor.name] = h
            self.angles[sensor.name] = np.array(sensor.wrap, int)
        self.history = History(history_length(self.sensors.values(), self.period), (c, nx))
        self.eye = np.eye(nx)
        #: the instants whose readings may arrive late, each with its covariance P_s and the product
        #: M of the filter's steps since (Larsen's method, :meth:`late_update`)
        self.waiting: dict[int, list] = {}
        late = [sensor.period_steps(self.period) for sensor in self.sensors.values()
                if sensor.longest_latency > 0]
        self.late_stride = int(np.gcd.reduce(late)) if late else 0

    # -- the model ---------------------------------------------------------------------------
    def dynamics(self, s: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:math:`F(s, u)` for states ``s`` (rows) and inputs ``u`` (rows)."""
        n = self.n
        x13, x46 = np.ascontiguousarray(s[:, :n].T), np.ascontiguousarray(s[:, n:2 * n].T)
        rate13 = self.model.stage1.rate(x13, x46)
        rate46 = self.model.last_rate(x13, x46, np.ascontiguousarray(u.T))
        return np.concatenate([rate13.T, rate46.T, np.zeros((len(s), self.nx - 2 * n))], axis=1)

    def unforced(self, s: np.ndarray) -> np.ndarray:
        """:math:`(R(x_{13}) x_{46}, f(x))` for states ``s`` (rows): F without the input's term,
        which on both vehicles does not depend on the state (g is the constant inverse inertia,
        the thrust matrix fixed), so that the Jacobian is this one's."""
        n = self.n
        x13, x46 = np.ascontiguousarray(s[:, :n].T), np.ascontiguousarray(s[:, n:2 * n].T)
        return np.concatenate([self.model.stage1.rate(x13, x46).T, self.model.drift(x13, x46).T], axis=1)

    def predict(self, u: np.ndarray) -> None:
        """One control period ahead under the inputs ``u`` (rows), every copy."""
        c, nx = self.s.shape
        n2 = 2 * self.n  # the biases enter nothing but the readings: their columns of A are I's
        step = 1e-6 * np.maximum(1.0, np.abs(self.s[:, :n2]))  # (c, 2n)
        probes = np.repeat(self.s[:, None, :], 2 * n2, axis=1)  # (c, 4n, nx)
        j = np.arange(n2)
        probes[:, j, j] += step
        probes[:, n2 + j, j] -= step
        values = self.unforced(probes.reshape(-1, nx)).reshape(c, 2 * n2, n2)
        jacobian = np.zeros((c, nx, nx))
        difference = (values[:, :n2] - values[:, n2:]) / (2.0 * step[:, :, None])
        jacobian[:, :n2, :n2] = difference.transpose(0, 2, 1)
        a = self.eye + self.period * jacobian
        self.s = self.s + self.period * self.dynamics(self.s, u)
        self.P = a @ self.P @ a.transpose(0, 2, 1) + self.period * self.Q
        for tracker in self.waiting.values():
            tracker[1] = a @ tracker[1]

    def update(self, name: str, arrivals, k: int) -> None:
        """Fuse sensor ``name``'s readings that arrived at instant ``k`` (late ones by
        :meth:`late_update`)."""
        use = arrivals.arrived & arrivals.valid
        if not use.any():
            return
        now = use & (arrivals.step == k)
        for step in sorted(set(arrivals.step[use & ~now].tolist())):
            self.late_update(name, arrivals, use & (arrivals.step == step), step)
        if not now.any():
            return
        h, r, innovation = self._innovation(name, arrivals, now, self.s)
        ph = self.P @ h.T  # (c, nx, d)
        s = h @ ph + r
        gain = np.linalg.solve(s, ph.transpose(0, 2, 1)).transpose(0, 2, 1)  # P H^T S^-1
        state = self.s + (gain @ innovation[:, :, None])[:, :, 0]
        ikh = self.eye - gain @ h
        cov = ikh @ self.P @ ikh.transpose(0, 2, 1) + gain @ r @ gain.transpose(0, 2, 1)
        self.s = np.where(now[:, None], state, self.s)
        self.P = np.where(now[:, None, None], cov, self.P)
        for tracker in self.waiting.values():
            tracker[1] = np.where(now[:, None, None], ikh @ tracker[1], tracker[1])

    def late_update(self, name: str, arrivals, use: np.ndarray, step: int) -> None:
        """Fuse the readings of copies ``use`` valid at instant ``step``, before now: Larsen's
        method (T. D. Larsen et al., "Incorporation of time delayed measurements in a discrete-time
        Kalman filter", IEEE CDC 1998). The innovation is against the estimate of ``step``, its
        covariance :math:`S = H P_s H^T + R` with that instant's covariance, the gain
        :math:`K = M P_s H^T S^{-1}` with M the product of every :math:`(I - K_j H_j) A_j` since,
        and :math:`P \\leftarrow P - K S K^T`; the instant's own estimate and :math:`P_s` take it
        too (another late reading of that instant is then fused after it, in sequence: exact; of
        another instant, with the M it had: an approximation that the sensor tables never
        need, the DVL's readings arriving before the next one is taken)."""
        tracker = self.waiting.get(step)
        if tracker is None:  # older than the filter remembers: skipped
            return
        p_s, m = tracker
        ref = self.history.at(np.full(len(use), step), -1, self.s)
        h, r, innovation = self._innovation(name, arrivals, use, ref)
        ph = p_s @ h.T
        s = h @ ph + r
        past_gain = np.linalg.solve(s, ph.transpose(0, 2, 1)).transpose(0, 2, 1)  # P_s H^T S^-1
        gain = m @ past_gain
        state = self.s + (gain @ innovation[:, :, None])[:, :, 0]
        cov = self.P - gain @ s @ gain.transpose(0, 2, 1)
        cov = 0.5 * (cov + cov.transpose(0, 2, 1))
        self.s = np.where(use[:, None], state, self.s)
        self.P = np.where(use[:, None, None], cov, self.P)
        # the estimate and covariance of that instant take the reading too, for another sensor's
        # reading of the same instant still on its way (the DVL's and the fix's of one second)
        past = ref + (past_gain @ innovation[:, :, None])[:, :, 0]
        self.history.values[step % self.history.length] = np.where(use[:, None], past, ref)
        tracker[0] = np.where(use[:, None, None], p_s - past_gain @ s @ past_gain.transpose(0, 2, 1), p_s)

    def _innovation(self, name: str, arrivals, use: np.ndarray, ref: np.ndarray):
        """``(H, R, y - H ref)`` of sensor ``name``'s readings against the states ``ref`` (rows)."""
        h, sensor = self.H[name], self.sensors[name]
        predicted = ref @ h.T
        innovation = np.where(use[:, None], arrivals.value, predicted) - predicted
        wrap = self.angles[name]
        if len(wrap):
            innovation[:, wrap] = np.remainder(innovation[:, wrap] + np.pi, 2 * np.pi) - np.pi
        r = sensor.reading_covariance(ref)
        return h, r, innovation

    def rows(self, t, arrivals, u):
        k = self.step_of(t)
        if k > 0:
            self.predict(u)
        for name in self.sensors:
            self.update(name, arrivals[name], k)
        self.history.put(k, self.s)
        for old in [s for s in self.waiting if k - s >= self.history.length - 1]:
            del self.waiting[old]  # no reading of it can arrive any more
        if k % self.late_stride == 0 and self.late_stride:  # a late sensor reads now: follow it
            self.waiting[k] = [self.P.copy(), np.broadcast_to(self.eye, self.P.shape).copy()]
        n = self.n
        return self.s[:, :n].copy(), self.s[:, n:2 * n].copy(), self.P[:, :2 * n, :2 * n].copy()
