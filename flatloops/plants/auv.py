"""The AUV in MuJoCo (``assets/auv.xml``) with its hydrodynamics callback.

The measured state is :math:`x_{13} = (x, y, \\psi)` [m, m, rad] and the body-frame velocity
:math:`x_{46} = (u, v, r)` [m/s, m/s, rad/s] (what a DVL and a gyro give). The heading is the
hinge angle, continuous: it is never wrapped, and the references are continuous too.

Use it as a context manager (or call :meth:`AUVPlant.close`): the hydrodynamics callback serves
this plant's model only and is removed when the plant is closed.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from flatloops.method.columns import cos_sin
from flatloops.parameters.auv import BLUEROV2_HEAVY, AUVParameters
from flatloops.parameters.mjcf import asset_path
from flatloops.plants import callbacks, compiled_measure, native_hydrodynamics
from flatloops.plants.base import MujocoPlant, load_model
from flatloops.plants.hydrodynamics import HeaveParameters, Hydrodynamics

ASSET = "auv.xml"
DEPTH = 5.0  # [m] below the surface at the start of a run
LENGTH, BEAM = 0.457, 0.575  # frame [m]


class AUVPlant(MujocoPlant):
    """MuJoCo AUV whose planar motion obeys Eq. 47 with ``params``.

    Args:
        params: hydrodynamic parameters of the plant (default: BlueROV2 Heavy).
        heave: heave and buoyancy parameters.
        buoyancy: False switches buoyancy off (the hull sinks).
        hydrodynamics: False leaves the bare rigid body (for tests that show what the callback does).
        model: compiled model; default: the ``auv.xml`` asset.
        ctrl_limits: thrust saturation ``|Fu|``, ``|Fv|`` [N], ``|Fr|`` [N m] (MuJoCo ctrlrange).
        current, external_force: environmental disturbances (see
            :class:`~flatloops.plants.hydrodynamics.Hydrodynamics`).
    """

    def __init__(self, params: AUVParameters = BLUEROV2_HEAVY, heave: HeaveParameters | None = None,
                 buoyancy: bool = True, hydrodynamics: bool = True, model: mujoco.MjModel | None = None,
                 ctrl_limits=None, current: tuple[float, float] = (0.0, 0.0),
                 external_force: Callable[[float], tuple[float, float, float]] | None = None):
        if model is None:
            model = load_model(asset_path(ASSET))
        super().__init__(model, ["x", "y", "yaw"], ["surge", "sway", "yaw"], ctrl_limits)
        self.hydrodynamics = Hydrodynamics(model, params, heave, buoyancy, current, external_force)
        jid = {j: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ("x", "y", "heave", "yaw")}
        self._q = {j: int(model.jnt_qposadr[i]) for j, i in jid.items()}
        self._v = {j: int(model.jnt_dofadr[i]) for j, i in jid.items()}
        self._open = False
        index = [self._q["x"], self._q["y"], self._q["yaw"], self._v["x"], self._v["y"], self._v["yaw"]]
        #: measure_rows in C (flatloops.plants.compiled_measure), made on first use
        self._compiled = compiled_measure.MeasureKernel(compiled_measure.planar_measure, index, model.nq,
                                                        model.nv)
        #: whether the hydrodynamics run in C (else the Python callback: the reference, and the
        #: fallback where the C one cannot be built or serve this plant)
        self.native = False
        if hydrodynamics:
            self.native = callbacks.register_preferring_native(
                model, self.hydrodynamics, native_hydrodynamics.install(model, self.hydrodynamics))
            self._open = True

    def without_callbacks(self) -> AUVPlant:
        """The bare rigid hull (no hydrodynamics, no buoyancy callback)."""
        h = self.hydrodynamics
        return AUVPlant(h.params, h.heave, h.buoyancy, hydrodynamics=False)


    def close(self) -> None:
        """Remove the hydrodynamics callback (idempotent)."""
        if self._open:
            callbacks.unregister(self.model)
            self._open = False

    @property
    def depth(self) -> float:
        """Depth of the hull's centre below the surface [m]."""
        return -float(self.data.qpos[self._q["heave"]])

    def reset(self, x13: np.ndarray, x46: np.ndarray, depth: float = DEPTH) -> None:
        mujoco.mj_resetData(self.model, self.data)
        q, v = self.data.qpos, self.data.qvel
        q[self._q["x"]], q[self._q["y"]], q[self._q["yaw"]] = x13
        q[self._q["heave"]] = -depth
        c, s = math.cos(x13[2]), math.sin(x13[2])
        v[self._v["x"]] = c * x46[0] - s * x46[1]
        v[self._v["y"]] = s * x46[0] + c * x46[1]
        v[self._v["yaw"]] = x46[2]
        mujoco.mj_forward(self.model, self.data)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        q, v = self.data.qpos, self.data.qvel
        psi = q[self._q["yaw"]]
        c, s = math.cos(psi), math.sin(psi)
        xd, yd = v[self._v["x"]], v[self._v["y"]]
        return (np.array([q[self._q["x"]], q[self._q["y"]], psi]),
                np.array([c * xd + s * yd, -s * xd + c * yd, v[self._v["yaw"]]]))

    def measure_rows(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rows = self._compiled.rows(qpos, qvel)
        if rows is not None:
            return rows  # the arithmetic below, in C (bitwise the same)
        psi = qpos[:, self._q["yaw"]]
        c, s = cos_sin(psi)  # math.cos per copy, as measure()
        xd, yd = qvel[:, self._v["x"]], qvel[:, self._v["y"]]
        x13, x46 = np.empty((len(psi), 3)), np.empty((len(psi), 3))
        x13[:, 0], x13[:, 1], x13[:, 2] = qpos[:, self._q["x"]], qpos[:, self._q["y"]], psi
        x46[:, 0], x46[:, 1], x46[:, 2] = c * xd + s * yd, -s * xd + c * yd, qvel[:, self._v["yaw"]]
        return x13, x46

    def draw(self, x13: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The hull outline with a pointed bow, (N, 6, 3), and its centre (N, 3) [m]."""
        x13 = np.atleast_2d(x13)
        half_l, half_b = LENGTH / 2, BEAM / 2
        body = np.array([[half_l, half_b], [-half_l, half_b], [-half_l, -half_b], [half_l, -half_b],
                         [half_l + 0.15, 0.0], [half_l, half_b]])
        c, s = np.cos(x13[:, 2])[:, None], np.sin(x13[:, 2])[:, None]
        xs = x13[:, :1] + c * body[:, 0] - s * body[:, 1]
        ys = x13[:, 1:2] + s * body[:, 0] + c * body[:, 1]
        outline = np.stack([xs, ys, np.full_like(xs, -DEPTH)], axis=-1)
        centre = np.column_stack([x13[:, 0], x13[:, 1], np.full(len(x13), -DEPTH)])
        return outline, centre
