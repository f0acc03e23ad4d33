"""Industrial manipulators from example-robot-data (UR5, Franka Panda) as URDF text that both
MuJoCo and Pinocchio read.

:func:`robot_urdf` finds the URDF through the example-robot-data Python package (never a
hard-coded path) and converts it in memory: visual and collision elements are dropped (MuJoCo
cannot read their Collada meshes, and the benchmark needs no contact), ``<transmission>``,
``<gazebo>`` and ``<dynamics>`` elements are dropped (joint damping and friction become zero in the plant, the
state the controller's model assumes), and the Panda's two finger joints are locked (made fixed)
so that the robot has its 7 arm joints. Every ``<inertial>`` and joint limit is kept as written.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache

import numpy as np

from flatloops.errors import UnknownName


@dataclass(frozen=True)
class RobotInfo:
    """What the benchmark needs to know of a robot beyond its URDF.

    Attributes:
        loader: name of the example-robot-data loader.
        home: a configuration away from limits and singularities, the centre of the references [rad].
        tool: the tool point in the frame of the last joint's link [m] (UR5: tool0; Panda: the
            flange, panda_link8), which the recording draws the path of.
        locked: joints made fixed in the conversion.
    """

    loader: str
    home: tuple[float, ...]
    tool: tuple[float, float, float]
    locked: tuple[str, ...] = ()


ROBOTS = {
    "ur5": RobotInfo("ur5", (0.0, -1.2, 1.4, -1.8, -1.57, 0.0), (0.0, 0.0823, 0.0)),
    "panda": RobotInfo("panda", (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785), (0.0, 0.0, 0.107),
                       locked=("panda_finger_joint1", "panda_finger_joint2")),
}


def urdf_path(name: str) -> str:
    """Where example-robot-data installed the robot's URDF."""
    from example_robot_data.robots_loader import ROBOTS as LOADERS
    from example_robot_data.robots_loader import getModelPath

    if name not in ROBOTS:
        raise UnknownName(f"unknown robot {name!r}; known: {', '.join(ROBOTS)}")
    loader = LOADERS[ROBOTS[name].loader]
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    return os.path.join(getModelPath(relative), relative)


@cache
def robot_urdf(name: str) -> str:
    """The converted URDF text of robot ``name`` (see the module docstring)."""
    root = ET.parse(urdf_path(name)).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                link.remove(element)
    for element in root.findall("transmission") + root.findall("gazebo"):
        root.remove(element)
    for joint in root.iter("joint"):
        for dynamics in joint.findall("dynamics"):
            joint.remove(dynamics)
        if joint.get("name") in ROBOTS[name].locked:
            joint.set("type", "fixed")
            for limit in joint.findall("limit"):
                joint.remove(limit)
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class JointLimits:
    names: tuple[str, ...]
    lower: np.ndarray  #: [rad]
    upper: np.ndarray  #: [rad]
    effort: np.ndarray  #: [N m]


@cache
def joint_limits(name: str) -> JointLimits:
    """Names, position limits and effort limits of the robot's moving joints, in URDF order."""
    root = ET.fromstring(robot_urdf(name))
    names, lower, upper, effort = [], [], [], []
    for joint in root.iter("joint"):
        if joint.get("type") in ("revolute", "continuous", "prismatic"):
            limit = joint.find("limit")
            names.append(joint.get("name"))
            lower.append(float(limit.get("lower", "-inf")))
            upper.append(float(limit.get("upper", "inf")))
            effort.append(float(limit.get("effort")))
    return JointLimits(tuple(names), np.array(lower), np.array(upper), np.array(effort))
