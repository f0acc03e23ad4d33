"""The BlueROV2 Heavy in MuJoCo (``assets/rov.xml``): one body on a free joint, eight thrusters,
Fossen's hydrodynamics in a passive-force callback (:mod:`flatloops.plants.rov_hydrodynamics`).

The measured state is :math:`x_{13} = \\eta = (x, y, z, \\phi, \\theta, \\psi)` [m, rad] (NED
position, Euler zyx angles of MuJoCo's quaternion, heading in (-pi, pi]) and :math:`x_{46} = \\nu
= (u, v, w, p, q, r)` [m/s, rad/s] in the body frame (what a DVL and a gyro give), from the free
joint's ``qvel``: the world-frame velocity of the origin, rotated into the body, and the
body-frame angular velocity as it is. The input is the eight thrusts [N], ``ctrl`` of the motors
``T1`` .. ``T8``, clipped by MuJoCo's ctrlrange (+-40 N nominal).

Use it as a context manager (or call :meth:`ROVPlant.close`): the callback serves this plant's
model only and is removed when the plant is closed.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from flatloops.method.attitude import euler_from_quaternion, quaternion_from_euler, rotation, rotation_entries
from flatloops.parameters.mjcf import asset_path
from flatloops.parameters.rov import BLUEROV2_HEAVY_6DOF, ROVParameters
from flatloops.plants import callbacks, compiled_measure, native_rov
from flatloops.plants.base import MujocoPlant, load_model
from flatloops.plants.rov_hydrodynamics import (
    ACTUATORS,
    ROVHydrodynamics,
    ThrusterFailure,
    Waves,
    model_thrusters,
)

ASSET = "rov.xml"
LENGTH, BEAM, HEIGHT = 0.457, 0.575, 0.254  # frame [m]


class ROVPlant(MujocoPlant):
    """MuJoCo BlueROV2 Heavy whose motion obeys Fossen's equations with ``params``.

    Attributes:
        world_down: True: the world frame is NED (z down), for the recording's 3D view.

    Args:
        params: the plant's parameters (default: von Benzon et al.'s).
        ctrl_limits: thrust limit per thruster [N] (MuJoCo's ctrlrange; default +-40 N).
        current: constant world-frame (NED) current [m/s], in the relative velocity.
        waves: a wave-like :class:`Waves` force, or None.
        failure: a :class:`ThrusterFailure` (a thruster that delivers nothing from a time), or None.
        hydrodynamics: False leaves the bare rigid body in MuJoCo's gravity (for tests).
        model: compiled model; default: the ``rov.xml`` asset.
    """

    world_down = True

    def __init__(self, params: ROVParameters = BLUEROV2_HEAVY_6DOF, ctrl_limits=None,
                 current=(0.0, 0.0, 0.0), waves: Waves | None = None, failure: ThrusterFailure | None = None,
                 hydrodynamics: bool = True, model: mujoco.MjModel | None = None):
        if model is None:
            model = load_model(asset_path(ASSET))
        super().__init__(model, ["free"], list(ACTUATORS), ctrl_limits)
        self.hydrodynamics = ROVHydrodynamics(model, params, current, waves, failure)
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "free")
        self._q, self._v = int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])
        #: measure_rows in C (flatloops.plants.compiled_measure), made on first use
        self._compiled = compiled_measure.MeasureKernel(compiled_measure.rov_measure, self._q, self._v,
                                                        model.nq, model.nv)
        self._open = False
        self.native = False  #: whether the callback runs in C (else the Python reference)
        if hydrodynamics:
            self.native = callbacks.register_preferring_native(
                model, self.hydrodynamics, native_rov.install(model, self.hydrodynamics))
            self._open = True

    def without_callbacks(self) -> ROVPlant:
        """The bare rigid body (no hydrodynamics, no hydrostatics)."""
        return ROVPlant(self.hydrodynamics.params, hydrodynamics=False)

    def close(self) -> None:
        """Remove the callback (idempotent)."""
        if self._open:
            callbacks.unregister(self.model)
            self._open = False

    def reset(self, x13: np.ndarray, x46: np.ndarray) -> None:
        mujoco.mj_resetData(self.model, self.data)
        q, v = self.data.qpos, self.data.qvel
        phi, theta, psi = (float(a) for a in x13[3:6])
        q[self._q:self._q + 3] = x13[:3]
        q[self._q + 3:self._q + 7] = quaternion_from_euler(phi, theta, psi)
        v[self._v:self._v + 3] = rotation(phi, theta, psi) @ np.asarray(x46[:3], float)
        v[self._v + 3:self._v + 6] = x46[3:6]
        mujoco.mj_forward(self.model, self.data)

    @staticmethod
    def _state(qpos, qvel) -> tuple[list[float], list[float]]:
        """(eta, nu) of one copy from its free joint's 7 positions and 6 velocities, in Python
        floats (:meth:`measure` and :meth:`measure_rows` share it, so they agree bitwise)."""
        qw, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
        norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        phi, theta, psi = euler_from_quaternion(qw / norm, qx / norm, qy / norm, qz / norm)
        R = rotation_entries(phi, theta, psi)[0]
        vx, vy, vz = qvel[0], qvel[1], qvel[2]
        body = [R[0][i] * vx + R[1][i] * vy + R[2][i] * vz for i in range(3)]  # R^T qvel[0:3]
        return [qpos[0], qpos[1], qpos[2], phi, theta, psi], body + [qvel[3], qvel[4], qvel[5]]

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = self._q, self._v
        eta, nu = self._state(self.data.qpos[q:q + 7].tolist(), self.data.qvel[v:v + 6].tolist())
        return np.array(eta), np.array(nu)

    def measure_rows(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows = self._compiled.rows(qpos, qvel)
        if rows is not None:
            return rows  # _state of each copy, in C (bitwise the same)
        q, v = self._q, self._v
        states = [self._state(a, b) for a, b in zip(qpos[:, q:q + 7].tolist(), qvel[:, v:v + 6].tolist(),
                                                    strict=True)]
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def thruster_geometry(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (8, 3) [m] and axes (8, 3) of the thrusters in the body frame, read from
        the compiled model (sites and gears)."""
        positions, axes = model_thrusters(self.model)
        return np.array(positions), np.array(axes)

    def draw(self, x13: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frame's outline (top rectangle, bow, down the side, bottom rectangle), (N, 11, 3),
        and its centre (N, 3) [m], in the NED world frame."""
        x13 = np.atleast_2d(x13)
        hl, hb, hh = LENGTH / 2, BEAM / 2, HEIGHT / 2
        top = [[hl, hb, -hh], [-hl, hb, -hh], [-hl, -hb, -hh], [hl, -hb, -hh], [hl + 0.15, 0.0, -hh],
               [hl, hb, -hh]]
        bottom = [[hl, hb, hh], [-hl, hb, hh], [-hl, -hb, hh], [hl, -hb, hh], [hl, hb, hh]]
        body = np.array(top + bottom)
        out = np.empty((len(x13), len(body), 3))
        for j, eta in enumerate(x13):
            out[j] = eta[:3] + body @ rotation(float(eta[3]), float(eta[4]), float(eta[5])).T
        return out, x13[:, :3].copy()

    def thrust_arrows(self, x13: np.ndarray, u: np.ndarray,
                      scale: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
        """Arrows of the thrusts ``u`` (N, 8) [N] at the thrusters of poses ``x13`` (N, 6): origins
        and vectors (N, 8, 3) [m], ``scale`` [m/N] long (1 cm per newton)."""
        positions, axes = self.thruster_geometry()
        x13, u = np.atleast_2d(x13), np.atleast_2d(u)
        origins, vectors = np.empty((len(x13), 8, 3)), np.empty((len(x13), 8, 3))
        for j, eta in enumerate(x13):
            R = rotation(float(eta[3]), float(eta[4]), float(eta[5]))
            origins[j] = eta[:3] + positions @ R.T
            vectors[j] = (axes * (scale * u[j])[:, None]) @ R.T
        return origins, vectors
