"""One benchmark case end to end: build system, controller and trajectory, run, measure, record.

The command line and the tests go through :func:`run_case`, so that what CI checks is what a
user runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from flatloops.controllers import Setup, resolve, system_info
from flatloops.errors import InvalidParameter, RunTimeout
from flatloops.estimators import EstimatorSetup, resolve_estimator
from flatloops.method.gains import Gains
from flatloops.plants.base import MujocoPlant
from flatloops.runner.metrics import Metrics, compute_metrics
from flatloops.runner.sim import DEFAULT_RATE, Noise, Run, control_times, simulate
from flatloops.runner.watch import WATCH, LeftBehind, watched
from flatloops.scenarios import Conditions, compose
from flatloops.systems import SYSTEMS, System
from flatloops.trajectories.base import Reference, Trajectory
from flatloops.trajectories.preview import Preview
from flatloops.trajectories.sampled import sampled


@dataclass
class CaseResult:
    system: System
    trajectory: Trajectory
    gains: Gains
    plant: MujocoPlant
    run: Run
    metrics: Metrics
    requested_duration: float
    controller: str = "flatness"
    scenarios: tuple[str, ...] = ("nominal",)
    seed: int = 0
    law: object = None  #: the controller object (its model is the nominal one)
    params: dict | None = None  #: the controller parameters the user gave
    estimator: str | None = None  #: the estimator's label under sensing (None: no sensors)

    def settings(self) -> dict:
        """The run's settings, for reports."""
        return {
            "controller": self.controller,
            "scenarios": list(self.scenarios),
            "seed": self.seed,
            "duration": self.requested_duration,
            "rate": self.run.rate,
            "k1": self.gains.k1.tolist(),
            "k2": self.gains.k2.tolist(),
            **{f"k{i + 3}": k.tolist() for i, k in enumerate(getattr(self.gains, "more", ()))},
            "physics_dt": self.run.physics_dt,
            "substeps": self.run.substeps,
            "integrator": self.run.integrator,
            "steady_after": self.metrics.steady_after,
            **({"params": self.params} if self.params else {}),
            **({"estimator": self.estimator} if self.estimator is not None else {}),
        }


def run_case(
    system: str | System,
    trajectory: int,
    duration: float | None = None,
    rate: float = DEFAULT_RATE,
    k1=None,
    k2=None,
    controller="flatness",
    scenarios: tuple[str, ...] | list[str] = ("nominal",),
    seed: int = 0,
    match: bool = True,
    k_more=None,
    params=None,
    conditions: Conditions | None = None,
    physics_dt: float | None = None,
    timeout: float | None = None,
    watched: bool = False,
    estimator=None,
    estimator_params=None,
) -> CaseResult:
    """Simulate trajectory ``trajectory`` of ``system`` and compute its metrics.

    Args:
        duration: simulated time [s]; default: the system's.
        rate: control rate [Hz] (a scenario such as ``slow`` may replace it).
        k1, k2: flatness gains [1/s], one per axis or a single value; default: the system's.
            Every controller gets the same nominal poles from them (see
            :mod:`flatloops.controllers`; ``match=False`` hands them over unchanged).
        controller: a built-in name, an entry-point name, ``module:attribute``, a factory
            (a :class:`~flatloops.controllers.Controller` subclass) or a resolved
            :class:`~flatloops.controllers.ControllerSpec`; it is built fresh for this run.
        scenarios: names of :data:`flatloops.scenarios.SCENARIOS`, composed.
        seed: seed of the random scenarios (noise).
        k_more: gains of stages 3, 4, ... for chains of more stages (default: the system's).
        params: the controller's own parameters by name (``{"boundary_layer": 0.1}``), checked
            against what it declares (:attr:`~flatloops.controllers.Controller.parameters`).
        conditions: perturbations beyond the named scenarios (a sweep's magnitudes,
            :mod:`flatloops.runner.sweeps`), composed with them.
        physics_dt: the largest physics step [s] (shortened to divide the control period);
            default: the system's (:attr:`~flatloops.systems.System.physics_dt`).
        timeout: wall seconds the run may take, its start included (None: no limit); past it
            the run ends with status ``timeout`` and the samples taken until then.
        estimator: under the ``sensing`` scenario, what turns the sensors' readings into the state
            the controller receives: a built-in name (:mod:`flatloops.estimators`),
            ``module:attribute``, an entry point or a class; default ``truth`` (the true state).
            Another estimator without ``sensing`` is refused (it would have nothing to read).
        estimator_params: the estimator's own parameters by name.
        watched: run in a thread of its own while this one waits
            (:func:`flatloops.runner.watch.watched`), so that the timeout, and Ctrl-C, end the
            run even while its controller is blocked in ``step`` (what the command line does).

    The plant is closed (its callbacks removed) when the run is over; it can still draw.
    """
    arguments = (system, trajectory, duration, rate, k1, k2, controller, scenarios, seed, match, k_more,
                 params, conditions, physics_dt, estimator, estimator_params)
    if watched:
        return _run_watched(arguments, timeout)
    with WATCH.running(limit=timeout):
        return _run(start_case(*arguments))


def _run(started: StartedCase) -> CaseResult:
    case = started.case
    with case.plant as plant:
        run = simulate(plant, started.law, case.trajectory, case.duration, case.rate, noise=case.noise,
                       delay=case.delay, reference=case.reference, label=started.label,
                       input_bias=case.input_bias, actuators=case.actuators,
                       velocity_limits=case.velocity_limits, sensors=case.sensors,
                       estimator=started.estimator, seed=case.seed)
    return started.finish(run)


def _run_watched(arguments: tuple, timeout: float | None) -> CaseResult:
    """:func:`run_case` in a thread of its own; a run left behind, blocked in a call (its
    controller's step) past its limit or Ctrl-C, is finished here from the samples it took."""
    begun: list[StartedCase] = []

    def work() -> CaseResult:
        begun.append(start_case(*arguments))
        return _run(begun[0])

    try:
        return watched(work, timeout)
    except LeftBehind as left:
        if not begun or left.episode is None:  # still starting: building its plant or controller
            if left.reason == "interrupted":
                raise KeyboardInterrupt from None
            raise RunTimeout(0.0, [], f"it did not start within its wall-time limit of {timeout:g} s "
                                      "(the controller's build did not return)") from None
        left.episode.stopped(left.reason, timeout)
        return begun[0].finish(left.episode.run())


@dataclass
class StartedCase:
    """A case with its plant, reference and controller built, ready to simulate (alone with
    :func:`~flatloops.runner.sim.simulate`, or with others in :func:`~flatloops.runner.batch.simulate_batch`);
    :meth:`finish` turns its run into the :class:`CaseResult`. :func:`start_case` makes it."""

    system: System
    case: PreparedCase
    gains: Gains
    law: object
    label: str
    scenarios: tuple[str, ...]
    seed: int
    params: dict
    estimator: object = None  #: the run's estimator (None: the controller reads the state)
    estimator_label: str = "truth"

    def finish(self, run: Run) -> CaseResult:
        metrics = compute_metrics(run, self.system.steady_after)
        case = self.case
        gains = getattr(self.law, "gains", self.gains)
        return CaseResult(self.system, case.trajectory, gains, case.plant, run, metrics, float(case.duration),
                          self.label, self.scenarios, self.seed, self.law, self.params,
                          self.estimator_label if case.sensors is not None else None)


def start_case(system: str | System, trajectory: int, duration: float | None = None,
               rate: float = DEFAULT_RATE, k1=None, k2=None, controller="flatness", scenarios=("nominal",),
               seed: int = 0, match: bool = True, k_more=None, params=None,
               conditions: Conditions | None = None, physics_dt: float | None = None, estimator=None,
               estimator_params=None) -> StartedCase:
    """Everything :func:`run_case` does before the run (same arguments): the plant is open
    (close it when done)."""
    sys_ = SYSTEMS.get(system) if isinstance(system, str) else system
    spec = resolve(controller)
    spec.check_system(sys_.name)
    estimator_spec = resolve_estimator(estimator)
    estimator_spec.check_system(sys_.name)
    more = sys_.more_gains if k_more is None else [m if m is not None else d
                                                    for m, d in zip(k_more, sys_.more_gains, strict=True)]
    gains = Gains.of(sys_.k1 if k1 is None else k1, sys_.k2 if k2 is None else k2, sys_.n, *more)
    case = prepare_case(sys_, trajectory, duration, rate, scenarios, seed, conditions, physics_dt)
    if case.sensors is None and not estimator_spec.truth:
        case.plant.close()
        raise InvalidParameter(f"estimator {estimator_spec.label!r} needs the sensors' readings: add the "
                               "sensing scenario (--scenario sensing, composable: sensing+real); without it"
                               " the controller reads the state (estimator truth)")
    try:
        law = spec.build(case.setup(gains, match, params))
        built = None
        if case.sensors is not None and not estimator_spec.truth:
            built = estimator_spec.build(case.estimator_setup(law, estimator_params))
    except BaseException:
        case.plant.close()
        raise
    return StartedCase(sys_, case, gains, law, spec.label, tuple(scenarios), seed, dict(params or {}),
                       built, estimator_spec.label)


@dataclass
class PreparedCase:
    """A case ready to run: the plant with the scenario's physics (open: close it, or use it
    as a context manager), the reference sampled at the control instants, and the loop's
    conditions. :func:`run_case` and the Gymnasium environments start from it."""

    system: System
    trajectory: Trajectory
    plant: MujocoPlant
    t: np.ndarray  #: control instants [s]
    reference: Reference  #: sampled at ``t``
    duration: float  #: [s]
    rate: float  #: control rate [Hz], after the scenario
    noise: Noise | None
    noise_std: tuple | None  #: the scenario's noise (std on x13, x46), for other seeds
    delay: int  #: samples between computing and applying an input
    input_bias: np.ndarray | None = None  #: the scenario's constant input disturbance
    #: the actuators between the law and the plant (:mod:`flatloops.plants.actuators`), or None
    actuators: object | None = None
    velocity_limits: tuple | None = None  #: [rad/s] where the machine stops the run, or None
    sensors: tuple | None = None  #: the sensors between the plant and the estimator, or None
    seed: int = 0  #: the seed of the scenario's randoms (the noise, the readings)

    def estimator_setup(self, law, params=None) -> EstimatorSetup:
        """What an estimator is given at the start (the controller's system and nominal model,
        the sensors, the initial state)."""
        setup = getattr(law, "setup", None)
        info = setup.system if setup is not None else system_info(self.system, self.rate,
                                                                   self.plant.input_limits())
        model = self.system.make_model()
        if hasattr(model, "for_limits"):
            model = model.for_limits(info.u_limits)
        x13, x46 = (np.array(v, float) for v in self.trajectory.initial_state())
        sensors = MappingProxyType({s.name: s for s in self.sensors})
        return EstimatorSetup(info, model, sensors, 1.0 / self.rate, (x13, x46),
                              MappingProxyType(dict(params or {})))

    def setup(self, gains: Gains, match: bool = True, params=None) -> Setup:
        """What a controller is given at the start (the nominal model, built fresh; the
        actuators' limits as this run's plant has them)."""
        ref = self.reference
        info = system_info(self.system, self.rate, self.plant.input_limits())
        preview = Preview(self.trajectory.sample, self.t, ref, float(self.t[-1]))
        model = self.system.make_model()
        if hasattr(model, "for_limits"):  # a model whose allocation must keep the run's limits
            model = model.for_limits(info.u_limits)
        return Setup(info, model, gains, type(ref)(*(f[0] for f in ref)), match,
                     MappingProxyType(dict(params or {})), preview)


def prepare_case(system: System, trajectory: int, duration: float | None = None,
                 rate: float = DEFAULT_RATE, scenarios=("nominal",), seed: int = 0,
                 conditions: Conditions | None = None, physics_dt: float | None = None) -> PreparedCase:
    """Validate a case and build its plant and reference (see :func:`run_case` for the
    arguments); a reference that leaves the joint limits is refused here."""
    traj_cls = system.trajectories.get(trajectory)
    named = compose(tuple(scenarios), system.name)
    conditions = named if conditions is None else named.merge(conditions)
    duration = system.duration if duration is None else duration
    rate = conditions.rate or rate
    noise = Noise(*conditions.noise_std, seed=seed) if conditions.noise_std else None
    t = control_times(duration, rate, system.n)
    plant = system.plant(check_physics_dt(physics_dt), **conditions.plant_options)
    try:
        traj = system.make_trajectory(traj_cls, plant)
        reference = sampled(traj, t)  # once: the limit check and the run share it
        if system.joint_limits is not None:
            check_joint_limits(traj.number, t, reference.p, *system.joint_limits)
        if system.reference_check is not None:
            system.reference_check(traj.number, t, reference.p)
    except BaseException:
        plant.close()
        raise
    bias = None if conditions.input_bias is None else np.array(conditions.input_bias, float)
    return PreparedCase(system, traj, plant, t, reference, duration, rate, noise, conditions.noise_std,
                        conditions.delay, bias, conditions.actuators, conditions.velocity_limits,
                        conditions.sensors, seed)


def check_physics_dt(physics_dt: float | None) -> float | None:
    """``physics_dt`` [s], refused unless None (the system's) or finite and > 0."""
    if physics_dt is not None and not (isinstance(physics_dt, (int, float)) and math.isfinite(physics_dt)
                                       and physics_dt > 0):
        raise InvalidParameter(f"physics step {physics_dt!r} s is not allowed: it must be a finite number "
                               "> 0 s (the largest step; it is shortened to divide the control period)")
    return physics_dt


def check_joint_limits(number: int, t: np.ndarray, p: np.ndarray, lower, upper, names) -> None:
    """Refuse, before running, reference ``number`` whose samples ``p`` at times ``t`` [s] leave
    the joint limits [rad]; the message names the joint."""
    outside = (p < np.asarray(lower)) | (p > np.asarray(upper))
    if outside.any():
        k, i = np.argwhere(outside)[0]
        raise InvalidParameter(
            f"trajectory {number} leaves the limits of joint {names[i]!r} "
            f"[{lower[i]:.4g}, {upper[i]:.4g}] rad: it reaches {p[k, i]:.4g} rad at t = {t[k]:.3f} s")


def record_case(result: CaseResult, path: str | Path, summary: str = "",
                recording_id: str | None = None) -> Path:
    """Write the Rerun recording of ``result`` to ``path``."""
    from flatloops.runner.record import SCENE_HZ, Scene, write_recording  # rerun loads only to record

    run, plant = result.run, result.plant
    stride = max(1, round(run.rate / SCENE_HZ))
    arrows = getattr(plant, "thrust_arrows", None)
    scene = Scene(run.t[::stride], *plant.draw(run.x13[::stride]), plant.draw(run.x13_ref[::stride])[1],
                  arrows(run.x13[::stride], run.u[::stride]) if arrows is not None else None,
                  down=bool(getattr(plant, "world_down", False)))
    labels = {"x13": result.system.x13_labels, "x46": result.system.x46_labels,
              "u": result.system.u_labels}
    truth = {}  # what the scenario made true, beside the controller's estimates of it
    if run.input_bias is not None:
        truth["input_disturbance"] = run.input_bias
    pin_model = getattr(getattr(getattr(result.law, "setup", None), "model", None), "pin_model", None)
    if "parameters" in run.estimates and pin_model is not None and hasattr(plant, "inertial_parameters"):
        truth["parameters"] = plant.inertial_parameters(pin_model)
    return write_recording(path, result.system.name, run, labels, scene, summary, recording_id, truth)
