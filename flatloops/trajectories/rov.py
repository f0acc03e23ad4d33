"""The eight references of the six-degree-of-freedom ROV: (x, y, z, phi, theta, psi) in the NED
world frame [m, rad] (z is the depth, down), Euler zyx angles. Each starts from rest at an offset
from its reference, 5 m deep. Every heading stays within +-(pi - 0.5) rad and every pitch within
+-75 deg (:func:`flatloops.method.attitude.check_attitude` refuses any other)."""

from __future__ import annotations

import numpy as np

from flatloops.registry import Registry
from flatloops.trajectories.auv import FigureEight as PlanarFigureEight
from flatloops.trajectories.auv import Waypoints
from flatloops.trajectories.base import Reference, Trajectory, smootherstep

#: Builders of the ROV's trajectories, by number (they take no argument).
ROV_TRAJECTORIES: Registry[int, type[Trajectory]] = Registry("rov trajectory")

DEPTH = 5.0  #: the depth of the start [m]
OFFSET = np.array([0.3, -0.2, 0.2, 0.05, -0.05, 0.2])  #: default start offset [m, rad]


def _columns(*columns) -> np.ndarray:
    return np.column_stack(columns)


@ROV_TRAJECTORIES.add(1)
class StationKeeping(Trajectory):
    number = 1
    purpose = ("station keeping 5 m deep from a start 0.7 m and 0.44 rad away (against a 0.23 m/s current "
               "under --scenario disturbance)")

    def __init__(self):
        self.start_offset = np.array([0.5, -0.4, 0.3, 0.15, -0.1, 0.4])

    def sample(self, t):
        p = np.zeros((len(t), 6))
        p[:, 2] = DEPTH
        return Reference(p, np.zeros_like(p), np.zeros_like(p))


class Helix(Trajectory):
    """Circle of radius ``radius`` [m] at ``omega`` [rad/s], descending at ``sink`` [m/s], pitch
    ``pitch * sin(omega t)`` [rad] and heading ``swing * sin(omega t)`` [rad]."""

    def __init__(self, radius: float, omega: float, sink: float, pitch: float, swing: float):
        self.radius, self.omega, self.sink, self.pitch, self.swing = radius, omega, sink, pitch, swing
        self.start_offset = OFFSET

    def sample(self, t):
        r, w = self.radius, self.omega
        s, c = np.sin(w * t), np.cos(w * t)
        z0 = np.zeros_like(t)
        return Reference(
            _columns(r * s, r * (1 - c), DEPTH + self.sink * t, z0, self.pitch * s, self.swing * s),
            _columns(r * w * c, r * w * s, z0 + self.sink, z0, self.pitch * w * c, self.swing * w * c),
            _columns(-r * w**2 * s, r * w**2 * c, z0, z0, -self.pitch * w**2 * s, -self.swing * w**2 * s),
        )


@ROV_TRAJECTORIES.add(2)
class SlowHelix(Helix):
    number = 2
    purpose = "helix: radius 2 m at 0.2 m/s, descending 0.05 m/s, pitch +-10 deg, heading +-0.5 rad"

    def __init__(self):
        super().__init__(2.0, 0.1, 0.05, np.radians(10.0), 0.5)


@ROV_TRAJECTORIES.add(3)
class LawnMower(Waypoints):
    number = 3
    purpose = ("lawn-mower survey: 4 m legs in 14 s, 1.5 m apart, 0.5 m deeper each leg, heading along "
               "each leg")

    def __init__(self):
        half = np.pi / 2
        super().__init__(
            [[0.0, -2.0, DEPTH, 0, 0, half], [0.0, 2.0, DEPTH, 0, 0, half],
             [1.5, 2.0, DEPTH + 0.5, 0, 0, -half], [1.5, -2.0, DEPTH + 0.5, 0, 0, -half]],
            durations=[14.0, 8.0, 14.0, 8.0], lap_shift=(3.0, 0.0, 1.0, 0.0, 0.0, 0.0), offset=OFFSET)


@ROV_TRAJECTORIES.add(4)
class Dive(Trajectory):
    number = 4
    purpose = "pure dive: from 5 m to 10 m deep in 20 s (quintic, 0.47 m/s at most), then hold"
    DROP, DURATION = 5.0, 20.0

    def __init__(self):
        self.start_offset = OFFSET

    def sample(self, t):
        s, ds, dds = smootherstep(np.asarray(t, float) / self.DURATION)
        p, v, a = (np.zeros((len(t), 6)) for _ in range(3))
        p[:, 2] = DEPTH + self.DROP * s
        v[:, 2] = self.DROP * ds / self.DURATION
        a[:, 2] = self.DROP * dds / self.DURATION**2
        return Reference(p, v, a)


@ROV_TRAJECTORIES.add(5)
class RollPitch(Trajectory):
    number = 5
    purpose = ("roll +-30 deg (10 s period) and pitch +-20 deg (14 s) in place, against the weak righting "
               "moment")
    ROLL, PITCH, W_ROLL, W_PITCH = np.radians(30.0), np.radians(20.0), 2 * np.pi / 10, 2 * np.pi / 14

    def __init__(self):
        self.start_offset = OFFSET

    def sample(self, t):
        p, v, a = (np.zeros((len(t), 6)) for _ in range(3))
        p[:, 2] = DEPTH
        for column, amplitude, w in ((3, self.ROLL, self.W_ROLL), (4, self.PITCH, self.W_PITCH)):
            p[:, column] = amplitude * np.sin(w * t)
            v[:, column] = amplitude * w * np.cos(w * t)
            a[:, column] = -amplitude * w**2 * np.sin(w * t)
        return Reference(p, v, a)


@ROV_TRAJECTORIES.add(6)
class FigureEight(Trajectory):
    number = 6
    purpose = "figure eight at constant depth: 6 m x 3 m lemniscate in 63 s, heading swinging +-0.5 rad"

    def __init__(self):
        self.start_offset = OFFSET
        self.planar = PlanarFigureEight()  # the AUV's (x, y, psi), lifted to 6 DOF at 5 m

    def sample(self, t):
        planar = self.planar.sample(t)
        out = []
        for k, field in enumerate(planar):
            lifted = np.zeros((len(t), 6))
            lifted[:, [0, 1, 5]] = field
            lifted[:, 2] = DEPTH if k == 0 else 0.0
            out.append(lifted)
        return Reference(*out)


@ROV_TRAJECTORIES.add(7)
class FastHelix(Helix):
    number = 7
    purpose = ("fast helix: radius 2 m at 0.8 m/s, descending 0.1 m/s, pitch +-10 deg (the drag saturates "
               "the thrusters)")

    def __init__(self):
        super().__init__(2.0, 0.4, 0.1, np.radians(10.0), 0.5)


@ROV_TRAJECTORIES.add(8)
class Setpoints(Waypoints):
    number = 8
    purpose = "setpoint sequence: four poses (2 m moves, 1 m depth, 90 deg turns, 15 deg roll) held 5 s each"

    def __init__(self):
        half, roll = np.pi / 2, np.radians(15.0)
        poses = [[0, 0, DEPTH, 0, 0, 0], [0, 0, DEPTH, 0, 0, 0], [2, 0, DEPTH, 0, 0, 0],
                 [2, 0, DEPTH, 0, 0, 0], [2, 2, DEPTH + 1, roll, 0, half], [2, 2, DEPTH + 1, roll, 0, half],
                 [0, 2, DEPTH + 1, 0, 0, half], [0, 2, DEPTH + 1, 0, 0, half]]
        super().__init__(poses, durations=[5.0, 10.0] * 4, lap_shift=(0.0,) * 6, offset=OFFSET)
