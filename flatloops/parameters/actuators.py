"""The machines' actuators as published, for the ``actuators`` scenario (the models are in
:mod:`flatloops.plants.actuators`).

- **Panda** (Franka's control-parameters table, libfranka ``rate_limiting.h`` and
  ``lowpass_filter.h``): torque limits 87, 87, 87, 87, 12, 12, 12 N m; torque rate at most
  1000 N m/s; every command through libfranka's first-order low-pass, 100 Hz cutoff by default;
  joint velocity limits 2.3925 (joints 1-4) and 2.871 (5-7) rad/s, where the robot stops with a
  reflex.
- **UR5** (ur_description ``joint_limits.yaml``): 150 N m (joints 1-3), 28 N m (4-6), 3.1416
  rad/s on every joint, where the controller stops the robot (a protective stop).
- **Planar and elastic arms** (our choice: no machine): a first-order motor lag of
  :data:`MOTOR_LAG` (the Panda's 100 Hz filter's time constant as the proxy of a current loop's)
  behind torque limits of about 1.2-1.4 times the largest torque any of the eight references
  needs after its first second under flatness (planar arm: 24.3, 8.4, 1.8 N m; elastic arms'
  rotors: 4.9, 1.9, 0.36 N m), so that the references fit and the start transients (up to 34 and
  42 N m) saturate.
- **AUV and ROV**: Blue Robotics T200 thrusters at 16 V (:mod:`flatloops.parameters.t200`); the
  planar AUV's generalized forces go to the BlueROV2 Heavy's four horizontal thrusters (the ROV's
  geometry, :mod:`flatloops.parameters.rov`).
"""

from __future__ import annotations

import math

from flatloops.parameters.rov import allocation_matrix

PANDA_TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  #: [N m]
PANDA_VELOCITY_LIMITS = (2.3925, 2.3925, 2.3925, 2.3925, 2.871, 2.871, 2.871)  #: [rad/s]
PANDA_TORQUE_RATE = 1000.0  #: [N m/s]
PANDA_CUTOFF = 100.0  #: libfranka's default low-pass cutoff [Hz]
UR5_VELOCITY_LIMITS = (3.1416,) * 6  #: [rad/s]

#: the motor lag of the planar and elastic arms [s]: 1 / (2 pi 100 Hz)
MOTOR_LAG = 1.0 / (2.0 * math.pi * 100.0)
ARM_TORQUE_LIMITS = (30.0, 10.0, 2.5)  #: the planar arm's motors [N m]
FLEX_ROTOR_LIMITS = (6.0, 2.5, 0.5)  #: the elastic arms' rotors [N m]


def auv_allocation() -> tuple[tuple[float, ...], ...]:
    """B of (Fu, Fv, Fr) = B f for the BlueROV2 Heavy's horizontal thrusters T1-T4: the ROV's
    allocation matrix's surge, sway and yaw rows over its first four columns."""
    b = allocation_matrix()
    return tuple(tuple(b[row][:4]) for row in (0, 1, 5))
