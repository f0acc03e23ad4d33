"""The 3-link planar arm in MuJoCo (``assets/planar_arm.xml``): a :class:`SerialArmPlant`
whose motors are in the MJCF file, with the perturbations of :mod:`flatloops.plants.serial`."""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from flatloops.parameters.friction import DryFriction
from flatloops.parameters.mjcf import asset_path
from flatloops.plants.serial import PAYLOAD_RADIUS, SerialArmPlant, SerialArmSpec, build_model

ASSET = "planar_arm.xml"
JOINTS = ("shoulder", "elbow", "wrist")
TOOL = (0.189, 0.0, 0.0)  # the end_effector site in link3 [m]

PLANAR_ARM = SerialArmSpec(lambda: mujoco.MjSpec.from_file(str(asset_path(ASSET))), JOINTS, TOOL)

__all__ = ["PAYLOAD_RADIUS", "ArmPlant", "perturbed_arm_model"]


def perturbed_arm_model(payload_mass: float = 0.0, inertia_scale=(1.0, 1.0, 1.0)) -> mujoco.MjModel:
    """The arm asset with a payload at the end effector and scaled link inertias."""
    return build_model(PLANAR_ARM, payload_mass, inertia_scale)


class ArmPlant(SerialArmPlant):
    """The planar arm; :meth:`link_lengths` feeds the task-space trajectory's inverse kinematics."""

    def __init__(self, payload_mass: float = 0.0, inertia_scale=None, ctrl_limits=None,
                 disturbance: Callable[[float], np.ndarray] | None = None,
                 friction: DryFriction | None = None):
        super().__init__(PLANAR_ARM, payload_mass, inertia_scale, ctrl_limits, disturbance, friction=friction)

    def link_lengths(self) -> np.ndarray:
        """Joint-to-joint lengths L1, L2 and joint-to-tip L3 [m], read from the model."""
        m = self.model
        return np.array([np.linalg.norm(m.body_pos[b]) for b in self._bodies[1:]]
                        + [np.linalg.norm(self.spec.tool)])
