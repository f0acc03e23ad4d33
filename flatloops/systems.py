"""The systems a user can run, by name: each bundles a MuJoCo plant, the controller's model,
eight trajectories, default gains and the labels used in tables and recordings."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco

from flatloops.method.attitude import check_attitude
from flatloops.method.gains import Gains
from flatloops.models.auv import AUVModel
from flatloops.models.base import TriangularModel
from flatloops.models.flex_arm import FlexArmModel
from flatloops.models.pinocchio_arm import PinocchioArm
from flatloops.models.rov import ROVModel
from flatloops.parameters.mjcf import asset_path
from flatloops.parameters.robots import ROBOTS, joint_limits, robot_urdf
from flatloops.parameters.rov import THRUST_LIMIT, THRUSTERS, allocation_matrix
from flatloops.plants.arm import ASSET, ArmPlant
from flatloops.plants.auv import AUVPlant
from flatloops.plants.base import MAX_PHYSICS_DT, MujocoPlant
from flatloops.plants.flex_arm import ROTOR_INERTIA, SOFT, STIFF, FlexArmPlant
from flatloops.plants.rov import ROVPlant
from flatloops.plants.serial import SerialArmPlant, SerialArmSpec
from flatloops.registry import Registry
from flatloops.trajectories.arm import ARM_TRAJECTORIES
from flatloops.trajectories.auv import AUV_TRAJECTORIES
from flatloops.trajectories.base import Trajectory
from flatloops.trajectories.flex_arm import FLEX_ARM_TRAJECTORIES
from flatloops.trajectories.joint_space import JOINT_SPACE_TRAJECTORIES, UR5_TRAJECTORIES
from flatloops.trajectories.rov import ROV_TRAJECTORIES
from flatloops.trajectories.task_space import ToolCircle  # noqa: F401  (registers UR5 trajectory 8)


@dataclass(frozen=True)
class System:
    """Everything a benchmark run of one system needs.

    Attributes:
        name: command-line name (``arm``).
        description: one line for ``--list``.
        make_plant: builds a fresh MuJoCo plant.
        make_model: builds the controller's model (independent of the plant object).
        trajectories: registry of trajectory classes by number.
        make_trajectory: builds trajectory ``cls`` for ``plant`` (its geometry).
        k1, k2: default gains [1/s], per axis.
        x13_labels, x46_labels, u_labels: names with units, per axis.
        e13_unit, e46_unit: units of the tracking errors in tables.
        effort_unit: unit of the control effort, the integral of ``|u|^2 dt``.
        duration: default run length [s].
        steady_after: start of the steady part of a run for the metrics [s].
        joint_limits: ``(lower, upper, names)``: a reference must stay inside [rad].
        u_limits: the nominal plant's input limits (MuJoCo's ctrlrange), None when unlimited.
        env_name: the name in the Gymnasium id ``flatloops/<env_name>-v0``.
        more_gains: default gains of stages 3, 4, ... [1/s] (empty for two stages).
        physics_dt: the largest physics step of its runs [s], chosen so that halving it moves
            flatness's nominal rms_e13 by less than 1 % on every trajectory (``python -m bench
            convergence`` measures it; docs/metrics.md, Physics step).
    """

    name: str
    description: str
    make_plant: Callable[[], MujocoPlant]
    make_model: Callable[[], TriangularModel]
    trajectories: Registry
    make_trajectory: Callable[[type[Trajectory], MujocoPlant], Trajectory]
    k1: tuple[float, ...]
    k2: tuple[float, ...]
    x13_labels: tuple[str, ...]
    x46_labels: tuple[str, ...]
    u_labels: tuple[str, ...]
    e13_unit: str
    e46_unit: str
    effort_unit: str
    duration: float
    steady_after: float
    joint_limits: tuple | None = None  #: (lower, upper, names) [rad], checked before a run
    u_limits: tuple[float, ...] | None = None  #: nominal input limits [N m or N]; None: unlimited
    env_name: str = ""  #: Gymnasium id ``flatloops/<env_name>-v0``
    more_gains: tuple[tuple[float, ...], ...] = ()  #: default K3, K4, ... for chains of more stages
    physics_dt: float = MAX_PHYSICS_DT  #: the largest physics step of its runs [s]
    #: ``check(number, t, p)`` that refuses a reference before the run (the ROV's Euler-angle
    #: range, :func:`flatloops.method.attitude.check_attitude`), or None
    reference_check: Callable | None = None
    #: B of tau = B u where the inputs are not one per axis (the ROV's thrusters), (n, inputs)
    input_matrix: tuple | None = None

    def plant(self, physics_dt: float | None = None, **options) -> MujocoPlant:
        """A fresh plant (``make_plant(**options)``) whose runs step at most ``physics_dt`` [s]
        (default: the system's :attr:`physics_dt`)."""
        plant = self.make_plant(**options)
        plant.max_physics_dt = self.physics_dt if physics_dt is None else physics_dt
        return plant

    def trajectory(self, number: int, plant: MujocoPlant) -> Trajectory:
        return self.make_trajectory(self.trajectories.get(number), plant)

    @property
    def n(self) -> int:
        """Inputs, and the reference's (flat output's) dimension."""
        return len(self.k1)

    @property
    def stages(self) -> int:
        return 2 + len(self.more_gains)

    def default_gains(self) -> Gains:
        return Gains.of(self.k1, self.k2, self.n, *self.more_gains)


#: every system by name (``arm``, ``auv``, ``ur5``, ...)
SYSTEMS: Registry[str, System] = Registry("system")

SYSTEMS.register(
    "arm",
    System(
        name="arm",
        description="3-link planar arm in the horizontal plane (paper Section 3), torque control",
        make_plant=ArmPlant,
        make_model=lambda: PinocchioArm(asset_path(ASSET)),
        trajectories=ARM_TRAJECTORIES,
        make_trajectory=lambda cls, plant: cls(plant.link_lengths()),
        k1=(5.0, 5.0, 5.0),
        k2=(20.0, 20.0, 20.0),
        x13_labels=("q1 [rad]", "q2 [rad]", "q3 [rad]"),
        x46_labels=("dq1 [rad/s]", "dq2 [rad/s]", "dq3 [rad/s]"),
        u_labels=("tau1 [N m]", "tau2 [N m]", "tau3 [N m]"),
        e13_unit="[rad]",
        e46_unit="[rad/s]",
        effort_unit="[(N m)^2 s]",
        duration=10.0,
        steady_after=3.0,
        env_name="Arm",
    ),
)

SYSTEMS.register(
    "auv",
    System(
        name="auv",
        description="3-DOF buoyant underwater vehicle, surge/sway/yaw (paper Section 4), thrust control",
        make_plant=AUVPlant,
        make_model=AUVModel,
        trajectories=AUV_TRAJECTORIES,
        make_trajectory=lambda cls, plant: cls(),
        k1=(1.0, 1.0, 1.0),
        k2=(4.0, 4.0, 4.0),
        x13_labels=("x [m]", "y [m]", "psi [rad]"),
        x46_labels=("u [m/s]", "v [m/s]", "r [rad/s]"),
        u_labels=("Fu [N]", "Fv [N]", "Fr [N m]"),
        e13_unit="[m, rad]",
        e46_unit="[m/s, rad/s]",
        effort_unit="[(N, N m)^2 s]",
        duration=40.0,
        steady_after=15.0,
        env_name="AUV",
    ),
)


def _robot(name: str, env_name: str, description: str, trajectories: Registry) -> System:
    limits = joint_limits(name)
    info = ROBOTS[name]
    spec = SerialArmSpec(lambda: mujoco.MjSpec.from_string(robot_urdf(name)), limits.names, info.tool,
                         tuple(limits.effort))
    n = len(limits.names)
    return System(
        name=name,
        description=description,
        make_plant=lambda **options: SerialArmPlant(spec, **options),
        make_model=lambda: PinocchioArm(urdf=robot_urdf(name)),
        trajectories=trajectories,
        make_trajectory=lambda cls, plant: cls(info.home, limits.lower, limits.upper),
        k1=(5.0,) * n,
        k2=(20.0,) * n,
        x13_labels=tuple(f"q{i + 1} [rad]" for i in range(n)),
        x46_labels=tuple(f"dq{i + 1} [rad/s]" for i in range(n)),
        u_labels=tuple(f"tau{i + 1} [N m]" for i in range(n)),
        e13_unit="[rad]",
        e46_unit="[rad/s]",
        effort_unit="[(N m)^2 s]",
        duration=10.0,
        steady_after=3.0,
        joint_limits=(limits.lower, limits.upper, limits.names),
        u_limits=tuple(float(x) for x in limits.effort),
        env_name=env_name,
    )


SYSTEMS.register("ur5", _robot(
    "ur5", "UR5", "Universal Robots UR5 from example-robot-data, 6 joints, gravity on", UR5_TRAJECTORIES))
SYSTEMS.register("panda", _robot(
    "panda", "Panda", "Franka Emika Panda from example-robot-data, 7 arm joints (fingers locked), gravity on",
    JOINT_SPACE_TRAJECTORIES))


def _flex_arm(name: str, env_name: str, stiffness: float, setting: str, gains: tuple[float, ...],
              physics_dt: float = MAX_PHYSICS_DT) -> System:
    return System(
        name=name,
        description=f"3-link planar arm with elastic joints (Spong's model, 4 stages), {setting} springs "
                    f"K = {stiffness:g} N m/rad, rotor torque control",
        make_plant=lambda **options: FlexArmPlant(stiffness, **options),
        make_model=lambda: FlexArmModel(asset_path("flex_arm.xml"), stiffness, ROTOR_INERTIA),
        trajectories=FLEX_ARM_TRAJECTORIES,
        make_trajectory=lambda cls, plant: cls(),
        k1=(gains[0],) * 3,
        k2=(gains[1],) * 3,
        more_gains=((gains[2],) * 3, (gains[3],) * 3),
        x13_labels=("q1 [rad]", "q2 [rad]", "q3 [rad]", "theta1 [rad]", "theta2 [rad]", "theta3 [rad]"),
        x46_labels=("dq1 [rad/s]", "dq2 [rad/s]", "dq3 [rad/s]", "dtheta1 [rad/s]", "dtheta2 [rad/s]",
                    "dtheta3 [rad/s]"),
        u_labels=("tau_m1 [N m]", "tau_m2 [N m]", "tau_m3 [N m]"),
        e13_unit="[rad]",
        e46_unit="[rad/s]",
        effort_unit="[(N m)^2 s]",
        duration=10.0,
        steady_after=3.0,
        env_name=env_name,
        physics_dt=physics_dt,
    )


# Default gains: the inner stages well above the outer ones, since the zero-order hold's error
# reaches the links through M^-1 K (stiffer springs need faster inner loops: 10x smaller errors
# for 2-4x the peak torque of the start transient; measured in docs/systems/flexarm.md).
SYSTEMS.register("flexarm", _flex_arm("flexarm", "FlexArm", SOFT, "soft", (20.0, 20.0, 60.0, 120.0)))
# The stiff springs' rotor mode (about 112 Hz) is damped by RK4 at 1 ms (h w = 0.7): halving the
# 1-ms step moved flatness's rms_e13 by 3.5 %, halving 0.5 ms by 0.2 % (docs/metrics.md, Physics step).
SYSTEMS.register("flexarm-stiff", _flex_arm("flexarm-stiff", "FlexArmStiff", STIFF, "stiff",
                                            (20.0, 40.0, 200.0, 600.0), physics_dt=5e-4))

# The BlueROV2 Heavy in 6 DOF: the attitude loops are stiffer than the position ones, since the
# righting moment (a 1 cm offset of the centre of buoyancy) hardly helps them.
SYSTEMS.register(
    "rov",
    System(
        name="rov",
        description="BlueROV2 Heavy in 6 DOF (surge ... yaw) with its eight thrusters, Fossen's model, "
                    "thrust allocation",
        make_plant=ROVPlant,
        make_model=ROVModel,
        trajectories=ROV_TRAJECTORIES,
        make_trajectory=lambda cls, plant: cls(),
        k1=(1.0, 1.0, 1.0, 2.0, 2.0, 2.0),
        k2=(4.0, 4.0, 4.0, 8.0, 8.0, 8.0),
        x13_labels=("x [m]", "y [m]", "z [m]", "phi [rad]", "theta [rad]", "psi [rad]"),
        x46_labels=("u [m/s]", "v [m/s]", "w [m/s]", "p [rad/s]", "q [rad/s]", "r [rad/s]"),
        u_labels=tuple(f"T{i + 1} [N]" for i in range(THRUSTERS)),
        e13_unit="[m, rad]",
        e46_unit="[m/s, rad/s]",
        effort_unit="[N^2 s]",
        duration=30.0,
        steady_after=12.0,
        u_limits=(THRUST_LIMIT,) * THRUSTERS,
        env_name="ROV",
        reference_check=check_attitude,
        input_matrix=allocation_matrix(),
    ),
)
