r"""A task-space reference for the UR5: the tool on a circle, mapped to joint references by
Pinocchio's inverse kinematics, with analytic derivatives.

The pose :math:`T_d(t)` keeps the home orientation and moves the ``tool0`` frame on a circle of
radius 0.1 m in the vertical y-z plane through its home position, at 0.2 Hz. For each time,
Newton's method on :math:`\log_6(T(q)^{-1} T_d)` finds :math:`q` to 1e-14 (warm-started from the
previous sample, the first from home); then, with the 6 x 6 frame Jacobian in the
world-aligned frame,

.. math::

    J \dot q = (\dot p_d, 0), \qquad J \ddot q = (\ddot p_d, 0) - \dot J \dot q .
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from flatloops.parameters.robots import robot_urdf
from flatloops.trajectories.base import Reference
from flatloops.trajectories.joint_space import UR5_TRAJECTORIES, JointSpace

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@UR5_TRAJECTORIES.add(8)
class ToolCircle(JointSpace):
    number = 8
    purpose = "task space: tool0 on a 0.1 m vertical circle at 0.2 Hz, orientation held (Pinocchio IK)"
    ROBOT, FRAME = "ur5", "tool0"
    RADIUS, FREQUENCY = 0.1, 0.2  # [m], [Hz]

    def __init__(self, home, lower, upper):
        super().__init__(home, lower, upper)
        self.model = pin.buildModelFromXML(robot_urdf(self.ROBOT))
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(self.FRAME)
        pin.framesForwardKinematics(self.model, self.data, self.home)
        self.home_pose = self.data.oMf[self.frame].copy()

    def tool(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired tool position [m] with its two time derivatives."""
        w, r = 2 * np.pi * self.FREQUENCY, self.RADIUS
        c, s = np.cos(w * t), np.sin(w * t)
        p = self.home_pose.translation + r * np.array([0.0, c - 1.0, s])
        return p, r * w * np.array([0.0, -s, c]), -r * w**2 * np.array([0.0, c, s])

    def inverse_kinematics(self, position: np.ndarray, q: np.ndarray) -> np.ndarray:
        target = pin.SE3(self.home_pose.rotation, position)
        for _ in range(50):
            pin.framesForwardKinematics(self.model, self.data, q)
            error = pin.log6(self.data.oMf[self.frame].actInv(target)).vector
            if np.abs(error).max() < 1e-14:
                return q
            jac = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.ReferenceFrame.LOCAL)
            q = q + np.linalg.solve(jac, error)
        raise ArithmeticError(f"inverse kinematics did not converge for the tool at {position}")

    def sample(self, t):
        t = np.asarray(t, float)
        n = len(self.home)
        out = Reference(np.empty((len(t), n)), np.empty((len(t), n)), np.empty((len(t), n)))
        q = self.home.copy()
        zero = np.zeros(3)
        for k, tk in enumerate(t):
            p, dp, ddp = self.tool(tk)
            q = self.inverse_kinematics(p, q)
            jac = pin.computeFrameJacobian(self.model, self.data, q, self.frame, LWA)
            dq = np.linalg.solve(jac, np.concatenate([dp, zero]))
            pin.computeJointJacobiansTimeVariation(self.model, self.data, q, dq)
            djac = pin.getFrameJacobianTimeVariation(self.model, self.data, self.frame, LWA)
            out.p[k], out.v[k] = q, dq
            out.a[k] = np.linalg.solve(jac, np.concatenate([ddp, zero]) - djac @ dq)
        return out
