"""The elastic-joint arm in MuJoCo (``assets/flex_arm.xml``): the planar arm's links, driven
through joint springs (fixed tendons) by world-mounted rotors, so that MuJoCo integrates exactly
Spong's reduced model (see the asset's header). The state is ``(q, theta)``, ``(q', theta')``;
the inputs are the rotor torques [N m].

Perturbations, as for the planar arm (:mod:`flatloops.plants.serial`): a payload at the end
effector, link inertia factors, rotor torque limits, an external link torque; and
``stiffness`` [N m/rad], the springs' K (the soft or stiff setting), and ``stiffness_scale``,
factors on it (a stiffness the controller's model does not know).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.paths import asset_path
from flatloops.plants.base import MujocoPlant
from flatloops.plants.serial import SerialArmSpec, build_model

ASSET = "flex_arm.xml"
LINKS = ("shoulder", "elbow", "wrist")
ROTORS = ("rotor1", "rotor2", "rotor3")
TOOL = (0.189, 0.0, 0.0)  # the end_effector site in link3 [m]
ROTOR_INERTIA = (0.01, 0.005, 0.002)  # J [kg m^2], as in the asset
SOFT, STIFF = 100.0, 1000.0  # K [N m/rad]

FLEX_ARM = SerialArmSpec(lambda: mujoco.MjSpec.from_file(str(asset_path(ASSET))), LINKS, TOOL)


class FlexArmPlant(MujocoPlant):
    """The elastic-joint arm with springs of stiffness ``stiffness`` [N m/rad] (per joint or one
    value) and the perturbations of the module docstring."""

    def __init__(self, stiffness=SOFT, payload_mass: float = 0.0, inertia_scale=None, ctrl_limits=None,
                 disturbance: Callable[[float], np.ndarray] | None = None, stiffness_scale=1.0):
        model = build_model(FLEX_ARM, payload_mass, inertia_scale)
        k = np.broadcast_to(np.asarray(stiffness, float) * np.asarray(stiffness_scale, float),
                            (len(LINKS),))
        if not np.all(np.isfinite(k) & (k > 0)):
            raise InvalidParameter(f"spring stiffness must be finite and > 0 N m/rad, got {k.tolist()}")
        for i in range(len(LINKS)):
            spring = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"spring{i + 1}")
            model.tendon_stiffness[spring] = k[i]
        super().__init__(model, [*LINKS, *ROTORS], list(ROTORS), ctrl_limits)
        self.stiffness = k.copy()
        self.disturbance = disturbance
        self._links = self.dof_index[: len(LINKS)]
        self._bodies = [int(model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)])
                        for j in LINKS]

    def step(self, substeps: int = 1) -> bool:
        if self.disturbance is not None:
            self.data.qfrc_applied[self._links] = self.disturbance(self.data.time)
        return super().step(substeps)

    def draw(self, x13: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The links as a polyline base-joints-tool (N, 5, 3) and the tool point (N, 3) [m]."""
        x13 = np.atleast_2d(x13)
        scratch = mujoco.MjData(self.model)
        tool = np.asarray(TOOL)
        out = np.empty((len(x13), len(LINKS) + 2, 3))
        for k, xk in enumerate(x13):
            scratch.qpos[self.qpos_index[: len(xk)]] = xk  # links (and rotors, drawn nowhere)
            mujoco.mj_kinematics(self.model, scratch)
            out[k, 0] = 0.0
            out[k, 1:-1] = scratch.xpos[self._bodies]
            out[k, -1] = scratch.xpos[self._bodies[-1]] + scratch.xmat[self._bodies[-1]].reshape(3, 3) @ tool
        return out, out[:, -1]
