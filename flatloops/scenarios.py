"""Benchmark scenarios: named, documented, seeded perturbations of the plant or the loop, never
of the controller's model. Scenarios compose with ``+`` (``mismatch+noise``); ``,`` lists several.

=============  ===================================================================================
scenario       what changes (arm | AUV)
=============  ===================================================================================
nominal        nothing
mismatch       arm: a 0.1 kg payload (30 mm sphere) at the end effector, link inertias x1.2, x0.8,
               x1.2 | AUV: added mass x1.3 (surge), x0.75 (sway), x1.3 (yaw); damping X_u x1.25,
               D_u x1.2, D_v x0.75, D_r x1.3 (the plant's MJCF or parameters, edited in code)
noise          Gaussian measurement noise, seeded: arm 1 mrad on angles, 10 mrad/s on rates |
               AUV 20 mm on x, y, 10 mrad on psi, 10 mm/s on u, v, 5 mrad/s on r
disturbance    arm: joint torque pulse (2, 1, 0.3) N m for 2.0 <= t < 2.2 s plus
               (0.5, 0.3, 0.1) sin(pi t) N m | AUV: a constant current (0.2, 0.1) m/s in the
               damping through the relative velocity, plus a slowly varying world-frame force
               (4 sin(2 pi t / 20), 4 cos(2 pi t / 25)) N and 0.2 sin(2 pi t / 30) N m
saturation     actuator limits in MuJoCo's ctrlrange, told to the controller in
               ``setup.system.u_limits`` (for anti-windup; most controllers ignore them):
               arm (10, 5, 1.5) N m | AUV (40, 40, 1) N, N, N m
bias           a constant input disturbance, added to every applied input (a torque or thrust
               offset): arm (1.0, 0.5, 0.15) N m | AUV (8, -6) N, 0.3 N m
slow           control at 100 Hz with one sample of delay (the first period holds u = 0)
friction       joint friction in the plant (manipulators only; docs/real-loop.md): the Panda's as
               Gaz et al. identified it (a sigmoid per joint), Coulomb with stiction plus viscous
               on the others (2 % and 0.2 %/(rad/s) of each torque limit)
actuators      each machine's actuators (:mod:`flatloops.plants.actuators`): libfranka's filter,
               rate and torque limits, and the velocity limits that stop the Panda and the UR5;
               a 1.6 ms motor lag and torque limits on the planar and elastic arms | T200
               thrusters at 16 V (measured map, dead band, 4-us commands, 30 ms lag)
real           friction + actuators + noise: the closest the suite comes to the machine
sensing        what each machine measures (:mod:`flatloops.parameters.sensors`; docs/sensing.md):
               quantized joint encoders at the machine's rate, no velocity sensor | IMU, DVL at
               5 Hz (0.19 s late, 5 % invalid), depth (ROV), an acoustic fix at 1 Hz; the
               controller receives an estimator's estimate (``--estimator``; default ``truth``).
               It replaces ``noise``'s Gaussian noise: the readings carry their own
=============  ===================================================================================

Elastic-joint arm (flexarm, flexarm-stiff): mismatch = the arm's 0.1 kg payload and link inertias
x1.2, x0.8, x1.2, plus spring stiffness x0.8, x1.2, x0.8; noise of 1 mrad on link and rotor
angles, 10 mrad/s on their rates; disturbance = the arm's link torques; saturation = rotor
torque limits (10, 2.5, 0.5) N m (about 70 % of the fast references' peaks); slow as the others
(its inner loops at 60-600 /s do not survive 100 Hz: every controller diverges, as reported).

The elastic arm's bias is on the rotors (its inputs): (1.0, 0.5, 0.15) N m.

ROV (6 DOF, eight thrusters): mismatch = added mass x1.3 on every axis, damping x1.25 on surge,
heave, pitch and x0.75 on sway, roll, yaw (linear and quadratic), and 0.1 L less displacement
(W - B = 1.96 N where the model has 0.98 N); noise = 20 mm on x, y, z, 10 mrad on the angles,
10 mm/s on u, v, w, 5 mrad/s on p, q, r; disturbance = a constant current (0.2, 0.1, 0.05) m/s
NED inside the callback's solve (the relative velocity in C_A and D, and M_A times the rate of
the current in the body frame) plus wave-like sinusoids (5, 3, 4) N world-frame and (0.3, 0.3,
0.2) N m body-frame with periods 6-13 s; saturation = thrust limits +-20 N (half the nominal); bias = 2 N
on the horizontal thrusters and 1.5 N on the vertical ones, alternating in sign; failure (this
system only) = thruster 1 (front right, horizontal) delivers nothing from t = 5 s; slow as the
others.

UR5 and Panda: bias = 3 % of each effort limit; mismatch = a 1 kg payload at the tool and link
inertias x1.2, x0.8, ... alternating; noise as the arm; disturbance = a torque pulse of 5 % of
each effort limit for 0.2 s at t = 2 s plus 2 % of it times sin(pi t); saturation = half the
effort limits; slow as the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.parameters import actuators as machines
from flatloops.parameters.auv import BLUEROV2_HEAVY, AUVParameters
from flatloops.parameters.friction import PANDA_GAZ, UR5_TORQUE_LIMITS, DryFriction, JointFriction
from flatloops.parameters.rov import BLUEROV2_HEAVY_6DOF, THRUST_LIMIT
from flatloops.parameters.sensors import SENSORS
from flatloops.plants.actuators import ActuatorModel, FrankaTorqueInterface, MotorLag, T200Thrusters
from flatloops.plants.hydrodynamics import Sinusoids
from flatloops.plants.rov_hydrodynamics import ThrusterFailure, Waves
from flatloops.registry import Registry, split_names

AUV_RIGID_MASS, AUV_RIGID_IZZ = 13.5, 0.37  # the hull of assets/auv.xml [kg], [kg m^2]


@dataclass(frozen=True)
class Conditions:
    """What a (composed) scenario sets for one run.

    Attributes:
        plant_options: keyword arguments of the system's plant (perturbations of the physics).
        noise_std: standard deviations of the measurement noise on (x13, x46), or None.
        rate: control rate [Hz] that replaces the requested one, or None.
        delay: samples of delay between computing and applying the input.
        random: whether the seed matters.
        input_bias: a constant input disturbance [N m or N] added to every applied input, or None.
        actuators: the actuators between the law and the plant
            (:mod:`flatloops.plants.actuators`), or None (every input applied as computed).
        velocity_limits: joint velocity limits [rad/s] where the machine stops the run (status
            ``stopped``), or None.
        sensors: the sensors between the plant and the estimator
            (:data:`flatloops.parameters.sensors.SENSORS`), or None (the controller reads the state).
    """

    plant_options: dict = field(default_factory=dict)
    noise_std: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    rate: float | None = None
    delay: int = 0
    random: bool = False
    input_bias: tuple[float, ...] | None = None
    actuators: object | None = None
    velocity_limits: tuple[float, ...] | None = None
    sensors: tuple | None = None

    def merge(self, other: Conditions) -> Conditions:
        clash = set(self.plant_options) & set(other.plant_options)
        if clash:
            raise InvalidParameter(f"scenarios set {sorted(clash)[0]!r} twice; compose different ones")
        if self.actuators is not None and other.actuators is not None:
            raise InvalidParameter("scenarios set the actuators twice; compose different ones")
        sensors = other.sensors or self.sensors
        return Conditions(
            {**self.plant_options, **other.plant_options},
            None if sensors else other.noise_std or self.noise_std,  # the readings carry their own
            other.rate or self.rate,
            max(self.delay, other.delay),
            random_sensors(sensors) if sensors else self.random or other.random,  # noise's seed: gone with it
            other.input_bias or self.input_bias,
            other.actuators or self.actuators,
            other.velocity_limits or self.velocity_limits,
            sensors,
        )


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    per_system: dict[str, Conditions]

    def applies(self, system: str) -> bool:
        """Whether this scenario is defined for ``system``."""
        return system in self.per_system

    def conditions(self, system: str) -> Conditions:
        if system not in self.per_system:
            raise InvalidParameter(f"scenario {self.name!r} is not defined for {system!r}")
        return self.per_system[system]


#: every scenario by name (``nominal``, ``mismatch``, ``noise``, ...)
SCENARIOS: Registry[str, Scenario] = Registry("scenario")


def _arm_disturbance(t: float) -> np.ndarray:
    pulse = np.array([2.0, 1.0, 0.3]) if 2.0 <= t < 2.2 else np.zeros(3)
    return pulse + np.array([0.5, 0.3, 0.1]) * math.sin(math.pi * t)


#: the AUV's slowly varying world-frame force [N, N, N m] (a Sinusoids: the C callback can carry it)
_auv_slow_force = Sinusoids((4.0, 4.0, 0.2), (20.0, 25.0, 30.0), (False, True, False))


def _auv_mismatch(p: AUVParameters = BLUEROV2_HEAVY) -> AUVParameters:
    added = lambda total, rigid, factor: rigid + factor * (total - rigid)  # noqa: E731
    return AUVParameters(
        Mu=added(p.Mu, AUV_RIGID_MASS, 1.3), Mv=added(p.Mv, AUV_RIGID_MASS, 0.75),
        Mr=added(p.Mr, AUV_RIGID_IZZ, 1.3), Xu=1.25 * p.Xu, Yv=p.Yv, Nr=p.Nr,
        Du=1.2 * p.Du, Dv=0.75 * p.Dv, Dr=1.3 * p.Dr)


ROBOT_NAMES = ("ur5", "panda")
FLEX_NAMES = ("flexarm", "flexarm-stiff")


def _both(conditions: Conditions) -> dict[str, Conditions]:
    return {name: conditions for name in ("arm", "auv", *ROBOT_NAMES, *FLEX_NAMES)}


class _TorqueDisturbance:
    """A joint-torque pulse of 5 % of each effort limit for 2.0 <= t < 2.2 s plus 2 % of it
    times sin(pi t) [N m] (the robots' disturbance)."""

    def __init__(self, effort: np.ndarray):
        self.effort = np.asarray(effort, float)

    def __call__(self, t: float) -> np.ndarray:
        pulse = 0.05 if 2.0 <= t < 2.2 else 0.0
        return self.effort * (pulse + 0.02 * math.sin(math.pi * t))


def _robot(scenario: str) -> dict[str, Conditions]:
    from flatloops.parameters.robots import joint_limits

    out = {}
    for name in ROBOT_NAMES:
        limits = joint_limits(name)
        n = len(limits.names)
        out[name] = {
            "mismatch": Conditions({"payload_mass": 1.0,
                                    "inertia_scale": tuple(1.2 if i % 2 == 0 else 0.8 for i in range(n))}),
            "noise": Conditions(noise_std=((1e-3,) * n, (1e-2,) * n), random=True),
            "disturbance": Conditions({"disturbance": _TorqueDisturbance(limits.effort)}),
            "saturation": Conditions({"ctrl_limits": tuple(0.5 * limits.effort)}),
            "bias": Conditions(input_bias=tuple(0.03 * limits.effort)),
        }[scenario]
    return out


#: the ROV's perturbations (module docstring)
ROV_MISMATCH = BLUEROV2_HEAVY_6DOF.scaled(added_mass=(1.3, 1.3, 1.3, 1.3, 1.3, 1.3),
                                          linear_damping=(1.25, 0.75, 1.25, 0.75, 1.25, 0.75),
                                          quadratic_damping=(1.25, 0.75, 1.25, 0.75, 1.25, 0.75),
                                          volume=0.0133)
ROV_CURRENT = (0.2, 0.1, 0.05)  #: NED [m/s]
ROV_WAVES = Waves((5.0, 3.0, 4.0, 0.3, 0.3, 0.2), (8.0, 11.0, 6.0, 7.0, 9.0, 13.0),
                  (0.0, 1.0, 2.0, 0.5, 1.5, 2.5))
ROV_FAILURE = ThrusterFailure(1, 5.0)  #: the front-right horizontal thruster, from t = 5 s


def _with_rov(conditions: dict[str, Conditions], rov: Conditions) -> dict[str, Conditions]:
    return {**conditions, "rov": rov}


SCENARIOS.register("nominal", Scenario("nominal", "the plant as the controller's model has it",
                                       _with_rov(_both(Conditions()), Conditions())))
SCENARIOS.register("mismatch", Scenario(
    "mismatch", "the plant differs from the controller's model (payload, inertias | added mass, damping)",
    {"arm": Conditions({"payload_mass": 0.1, "inertia_scale": (1.2, 0.8, 1.2)}),
     "auv": Conditions({"params": _auv_mismatch()}), **_robot("mismatch"),
     "rov": Conditions({"params": ROV_MISMATCH}),
     **{name: Conditions({"payload_mass": 0.1, "inertia_scale": (1.2, 0.8, 1.2),
                          "stiffness_scale": (0.8, 1.2, 0.8)}) for name in FLEX_NAMES}}))
SCENARIOS.register("noise", Scenario(
    "noise", "Gaussian measurement noise on positions and velocities, seeded",
    {"arm": Conditions(noise_std=((1e-3,) * 3, (1e-2,) * 3), random=True),
     "auv": Conditions(noise_std=((0.02, 0.02, 0.01), (0.01, 0.01, 0.005)), random=True),
     "rov": Conditions(noise_std=((0.02, 0.02, 0.02, 0.01, 0.01, 0.01),
                                  (0.01, 0.01, 0.01, 0.005, 0.005, 0.005)),
                       random=True),
     **{name: Conditions(noise_std=((1e-3,) * 6, (1e-2,) * 6), random=True) for name in FLEX_NAMES},
     **_robot("noise")}))
SCENARIOS.register("disturbance", Scenario(
    "disturbance", "external torque pulse and sinusoid | ocean current and a slowly varying force",
    {"arm": Conditions({"disturbance": _arm_disturbance}),
     "auv": Conditions({"current": (0.2, 0.1), "external_force": _auv_slow_force}),
     "rov": Conditions({"current": ROV_CURRENT, "waves": ROV_WAVES}),
     **_robot("disturbance"),
     **{name: Conditions({"disturbance": _arm_disturbance}) for name in FLEX_NAMES}}))
SCENARIOS.register("saturation", Scenario(
    "saturation", "actuator limits in the plant (ctrlrange), told to the controller",
    {"arm": Conditions({"ctrl_limits": (10.0, 5.0, 1.5)}),
     "auv": Conditions({"ctrl_limits": (40.0, 40.0, 1.0)}), **_robot("saturation"),
     "rov": Conditions({"ctrl_limits": (0.5 * THRUST_LIMIT,) * 8}),
     **{name: Conditions({"ctrl_limits": (10.0, 2.5, 0.5)}) for name in FLEX_NAMES}}))
SCENARIOS.register("bias", Scenario(
    "bias", "a constant input disturbance: every applied input is off by a fixed amount",
    {"arm": Conditions(input_bias=(1.0, 0.5, 0.15)),
     "auv": Conditions(input_bias=(8.0, -6.0, 0.3)),
     "rov": Conditions(input_bias=(2.0, -2.0, 2.0, -2.0, 1.5, -1.5, 1.5, -1.5)),
     **{name: Conditions(input_bias=(1.0, 0.5, 0.15)) for name in FLEX_NAMES},
     **_robot("bias")}))
SCENARIOS.register("slow", Scenario("slow", "control at 100 Hz with one sample of delay",
                                    _with_rov(_both(Conditions(rate=100.0, delay=1)),
                                              Conditions(rate=100.0, delay=1))))
SCENARIOS.register("failure", Scenario(
    "failure", "a thruster delivers nothing from t = 5 s on, unknown to the controller (rov only)",
    {"rov": Conditions({"failure": ROV_FAILURE})}))


#: The one scenario syntax, everywhere (command line, ``evaluate``, the environments): ``+``
#: composes scenarios into one (``mismatch+noise``: both at once), ``,`` lists scenarios to run
#: one after the other (``nominal,mismatch+noise``: two cases per trajectory), where a list is taken.
COMPOSE, LIST = "+", ","


def parse_scenario(text: str) -> tuple[str, ...]:
    """One (composed) scenario: ``"mismatch+noise"`` -> ``("mismatch", "noise")``, every name
    checked. A list (``"mismatch,noise"``) is refused where one scenario is meant, naming both
    spellings."""
    if LIST in text:
        raise InvalidParameter(f"scenario {text!r}: a run has one scenario; compose scenarios with "
                               f"'{COMPOSE}' ({text.replace(LIST, COMPOSE)!r}); ',' lists several scenarios "
                               "where a list is taken (suite --scenarios, evaluate)")
    names = tuple(split_names(text, "scenario", _known(), COMPOSE))
    for name in names:
        SCENARIOS.get(name)
    return names


def parse_scenario_list(text: str) -> list[str]:
    """Scenarios to run one after the other: ``"nominal,mismatch+noise"`` -> ``["nominal",
    "mismatch+noise"]`` (each composed one checked, as :func:`parse_scenario`)."""
    return [COMPOSE.join(parse_scenario(entry)) for entry in split_names(text, "scenario", _known(), LIST)]


def _known() -> str:
    return f"known: {', '.join(SCENARIOS.keys())}"


def applies(scenario: str, system: str) -> bool:
    """Whether every scenario of ``scenario`` (names joined by ``+``) is defined for ``system``."""
    return all(SCENARIOS.get(s).applies(system) for s in scenario.split("+"))


def is_random(scenario: str, system: str) -> bool:
    """Whether ``scenario`` (names joined by ``+``) depends on the seed on ``system`` (composed:
    under sensing the noise scenario's seed is gone with its noise)."""
    return compose(tuple(scenario.split("+")), system).random


def compose(names: tuple[str, ...] | list[str], system: str) -> Conditions:
    """The conditions of scenarios ``names`` applied together to ``system``."""
    out = Conditions()
    for name in names:
        out = out.merge(SCENARIOS.get(name).conditions(system))
    return out


def _friction() -> dict[str, Conditions]:
    return {name: Conditions({"friction": friction}) for name, friction in FRICTION.items()}


def _actuators() -> dict[str, Conditions]:
    return {name: Conditions(actuators=model, velocity_limits=ACTUATOR_VELOCITY_LIMITS.get(name))
            for name, model in ACTUATORS.items()}


def _real() -> dict[str, Conditions]:
    out = {}
    for name in ACTUATORS:
        parts = ("friction", "actuators", "noise") if name in FRICTION else ("actuators", "noise")
        out[name] = compose(parts, name)
    return out


#: the ``friction`` scenario's model per system, at its documented level (scale 1)
FRICTION: dict[str, JointFriction] = {
    "arm": DryFriction.of_limits(machines.ARM_TORQUE_LIMITS), "ur5": DryFriction.of_limits(UR5_TORQUE_LIMITS),
    "panda": PANDA_GAZ, **{name: DryFriction.of_limits(machines.FLEX_ROTOR_LIMITS) for name in FLEX_NAMES}}
#: the ``actuators`` scenario's actuator model per system (None: the published torque limits,
#: which the nominal plant has, and the velocity limits only)
ACTUATORS: dict[str, ActuatorModel | None] = {
    "arm": MotorLag(machines.MOTOR_LAG, machines.ARM_TORQUE_LIMITS), "ur5": None,
    "panda": FrankaTorqueInterface(machines.PANDA_TORQUE_LIMITS, machines.PANDA_CUTOFF,
                                   machines.PANDA_TORQUE_RATE),
    **{name: MotorLag(machines.MOTOR_LAG, machines.FLEX_ROTOR_LIMITS) for name in FLEX_NAMES},
    "auv": T200Thrusters(allocation=machines.auv_allocation()), "rov": T200Thrusters()}
#: joint velocity limits [rad/s] where the machine stops (``actuators``)
ACTUATOR_VELOCITY_LIMITS: dict[str, tuple[float, ...]] = {
    "panda": machines.PANDA_VELOCITY_LIMITS, "ur5": machines.UR5_VELOCITY_LIMITS}

SCENARIOS.register("friction", Scenario(
    "friction", "joint friction in the plant: Gaz et al.'s identified Panda model | Coulomb + viscous",
    _friction()))
SCENARIOS.register("actuators", Scenario(
    "actuators", "each machine's actuators: libfranka's filter and rate limit, motor lags, T200 thrusters; "
    "velocity limits stop the run", _actuators()))
SCENARIOS.register("real", Scenario(
    "real", "friction + actuators + noise: the closest the suite comes to the machine", _real()))
def random_sensors(sensors) -> bool:
    """Whether readings of ``sensors`` depend on the seed (noise, bias or dropouts; encoders'
    quantization alone does not)."""
    return any(sensor.random for sensor in sensors)


SCENARIOS.register("sensing", Scenario(
    "sensing", "what each machine measures: encoders | IMU, DVL, depth, acoustic fix; the controller gets "
    "an estimator's estimate",
    {name: Conditions(sensors=sensors, random=random_sensors(sensors)) for name, sensors in SENSORS.items()}))
