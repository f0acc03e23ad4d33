"""The elastic-joint arm in MuJoCo (``assets/flex_arm.xml``): the planar arm's links, driven
through joint springs (fixed tendons) by world-mounted rotors, so that MuJoCo integrates exactly
Spong's reduced model (see the asset's header). The state is ``(q, theta)``, ``(q', theta')``;
the inputs are the rotor torques [N m].

Perturbations, as for the planar arm (:mod:`flatloops.plants.serial`): a payload at the end
effector, link inertia factors, rotor torque limits, an external link torque; and
``stiffness`` [N m/rad], the springs' K (the soft or stiff setting), and ``stiffness_scale``,
factors on it (a stiffness the controller's model does not know); ``friction``: dry and viscous
friction on the rotors (the motor side, where the gearbox is).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.parameters.friction import DryFriction
from flatloops.parameters.mjcf import asset_path
from flatloops.plants.serial import SerialArmPlant, SerialArmSpec, build_model

ASSET = "flex_arm.xml"
LINKS = ("shoulder", "elbow", "wrist")
ROTORS = ("rotor1", "rotor2", "rotor3")
TOOL = (0.189, 0.0, 0.0)  # the end_effector site in link3 [m]
ROTOR_INERTIA = (0.01, 0.005, 0.002)  # J [kg m^2], as in the asset
SOFT, STIFF = 100.0, 1000.0  # K [N m/rad]

FLEX_ARM = SerialArmSpec(lambda: mujoco.MjSpec.from_file(str(asset_path(ASSET))), LINKS, TOOL)


class FlexArmPlant(SerialArmPlant):
    """The elastic-joint arm with springs of stiffness ``stiffness`` [N m/rad] (per joint or one
    value) and the perturbations of the module docstring; drawn as the planar arm is."""

    def __init__(self, stiffness=SOFT, payload_mass: float = 0.0, inertia_scale=None, ctrl_limits=None,
                 disturbance: Callable[[float], np.ndarray] | None = None, stiffness_scale=1.0,
                 friction: DryFriction | None = None):
        model = build_model(FLEX_ARM, payload_mass, inertia_scale)
        k = np.broadcast_to(np.asarray(stiffness, float) * np.asarray(stiffness_scale, float),
                            (len(LINKS),))
        if not np.all(np.isfinite(k) & (k > 0)):
            raise InvalidParameter(f"spring stiffness must be finite and > 0 N m/rad, got {k.tolist()}")
        for i in range(len(LINKS)):
            spring = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"spring{i + 1}")
            model.tendon_stiffness[spring] = k[i]
        super().__init__(FLEX_ARM, ctrl_limits=ctrl_limits, disturbance=disturbance, model=model,
                         extra_joints=ROTORS, actuators=ROTORS, friction=friction, friction_joints=ROTORS)
        self.stiffness = k.copy()
