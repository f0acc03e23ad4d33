"""Physics in the loop: MuJoCo steps the plant, the controller runs at its own rate.

At each control instant :math:`t_k = k T` the controller reads the measured state, computes
:math:`u_k`, and the plant holds :math:`u_k` (zero-order hold) for ``substeps`` physics steps of
:math:`T / \\text{substeps}` each, the largest step <= 1 ms that divides :math:`T`
(:data:`flatloops.plants.base.MAX_PHYSICS_DT`). The integrator is the model's (RK4 for the
shipped assets). The reference is sampled at all :math:`t_k` before the loop starts.

A run never raises on a failure of its own: divergence (non-finite or runaway V or u, or MuJoCo
resetting unstable physics), the controller raising, and Ctrl-C end it early, and the
:class:`Run` it returns holds every sample taken until then, with ``status`` saying why it ended.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from flatloops.controllers.output import ControlOutput, as_output
from flatloops.errors import (
    ControllerCrash,
    ControllerFailure,
    ControllerLost,
    Divergence,
    InvalidParameter,
    LimitStop,
    RunFailure,
    RunTimeout,
)
from flatloops.plants.base import MujocoPlant
from flatloops.runner.watch import WATCH
from flatloops.trajectories.base import Reference, Trajectory
from flatloops.util import debug
from flatloops.util.compute_time import ComputeLog, StepTimes
from flatloops.util.interrupts import noting_interrupts, users_interrupt

_new = tuple.__new__

DEFAULT_RATE = 1000.0  #: the control rate of a run unless told otherwise [Hz]

#: the statuses that end an episode of an environment as terminated (the system's own end)
TERMINAL = ("diverged", "failed", "stopped")

#: V or ``|u|^2`` beyond this counts as divergence (the run is lost long before).
RUNAWAY = 1e16


@dataclass
class Run:
    """Every sample of one closed-loop run, at the control instants (N samples).

    Arrays have shape (N, n) unless noted. ``u[k]`` is the input held over
    :math:`[t_k, t_{k+1})`; the last one is computed but never applied.
    """

    t: np.ndarray  #: (N,) time [s]
    x13: np.ndarray  #: measured configuration
    x46: np.ndarray  #: measured stage-2 state
    x13_ref: np.ndarray  #: reference :math:`x_{13}^d`
    x13_ref_dot: np.ndarray  #: :math:`\dot x_{13}^d`
    x46_star: np.ndarray  #: virtual control = stage-2 setpoint
    x46_star_dot: np.ndarray  #: its analytic time derivative
    u: np.ndarray  #: control input
    e13: np.ndarray
    e46: np.ndarray
    lyapunov: np.ndarray  #: (N,) V of Eq. 45
    rate: float  #: control rate [Hz]
    substeps: int  #: physics steps per control step
    physics_dt: float  #: [s]
    integrator: str
    #: "ok", "diverged", "failed" (the controller), "stopped" (the machine stopped it: a
    #: velocity limit), "timeout" (over its wall-time limit) or "interrupted"
    status: str = "ok"
    failure: RunFailure | None = None
    info: dict = field(default_factory=dict)
    #: the controller's estimates by name, (N, ...) each (NaN before a name first appears)
    estimates: dict = field(default_factory=dict)
    #: the actuators' limits [N m or N] (inf: unlimited), what ``saturated`` is measured against
    u_limits: np.ndarray | None = None
    #: the scenario's constant input disturbance (added to every applied input), or None
    input_bias: np.ndarray | None = None
    #: the time of each call of the controller's step (:mod:`flatloops.util.compute_time`), or None
    #: where the runner did not call it (an environment's agent)
    compute: StepTimes | None = None
    #: under sensing: the estimator's error, estimate - truth, on x13 and x46 (N, n each), else None
    est_e13: np.ndarray | None = None
    est_e46: np.ndarray | None = None
    #: under sensing, in a single run: every reading by sensor name, arrays ``(arrival [s], time of
    #: validity [s], valid, value...)`` per row; None elsewhere
    readings: dict | None = None

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    def __len__(self) -> int:
        return len(self.t)


#: Memory a run may take for its samples [bytes]; a longer run is refused before it starts.
MEMORY_BUDGET = 2 * 1024**3
#: Bytes per control step and axis for the samples (7 arrays of n floats, V, the reference),
#: plus per step: the time and V.
_BYTES_PER_STEP_AXIS, _BYTES_PER_STEP = 8 * 10, 8 * 2


def run_memory(steps: int, n: int) -> int:
    """Bytes the samples of a run of ``steps`` control steps on ``n`` axes take."""
    return (steps + 1) * (_BYTES_PER_STEP_AXIS * n + _BYTES_PER_STEP)


def check_timing(duration: float, rate: float, n: int = 1) -> int:
    """Validate a run's duration [s] and control rate [Hz] for a system of ``n`` axes; return the
    number of control steps. A run whose samples would exceed :data:`MEMORY_BUDGET` is refused."""
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise InvalidParameter(f"rate must be a finite number > 0 Hz, got {rate!r}")
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise InvalidParameter(f"duration must be a finite number > 0 s, got {duration!r}")
    product = duration * rate
    if not math.isfinite(product) or run_memory(int(min(product, 1e15)), n) > MEMORY_BUDGET:
        need = run_memory(int(min(product, 1e15)), n) if math.isfinite(product) else float("inf")
        raise InvalidParameter(
            f"a run of {duration:g} s at {rate:g} Hz has {product:.3g} control steps and needs "
            f"{need / 2**30:.3g} GiB for its samples; the budget is {MEMORY_BUDGET / 2**30:g} GiB: "
            "shorten the duration or lower the rate")
    steps = round(product)
    if steps < 1:
        raise InvalidParameter(
            f"duration {duration:g} s is shorter than one control period at {rate:g} Hz"
        )
    return steps


def control_times(duration: float, rate: float, n: int = 1) -> np.ndarray:
    """The control instants :math:`t_k = k / \\text{rate}`, k = 0..steps [s], validated for a
    system of ``n`` axes."""
    return np.arange(check_timing(duration, rate, n) + 1) * (1.0 / rate)


@dataclass(frozen=True)
class Noise:
    """Gaussian measurement noise: standard deviations on x13 and x46 (per axis), and the seed
    of its generator (the same seed gives the same noise, bitwise)."""

    std13: tuple[float, ...]
    std46: tuple[float, ...]
    seed: int = 0

    def samples(self, steps: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        return (rng.normal(size=(steps, n)) * np.asarray(self.std13),
                rng.normal(size=(steps, n)) * np.asarray(self.std46))


class Episode:
    """One closed-loop run, stepped one control instant at a time: the loop that
    :func:`simulate` and the Gymnasium environments (:mod:`flatloops.envs`) share.

    At instant k, :meth:`observe` reads the plant (adding the noise, if any) and returns what a
    controller is given, ``(t_k, x13, x46, ref_k)``; :meth:`apply` records the controller's
    output, checks it, holds its input for one period (after ``delay`` samples) and steps the
    physics. :meth:`run` returns the :class:`Run` of every sample so far.

    Args:
        plant: the MuJoCo plant (reset here to ``initial_state``).
        reference: the reference sampled at the control instants ``t``.
        t: the control instants [s], ``control_times(duration, rate)``.
        rate: control rate [Hz].
        n: dimension of the reference (the flat output); the state's halves x13, x46 may be
            larger (the elastic arm's (q, theta)), their first n entries being the flat output's;
            the inputs are the plant's actuators (the ROV's eight thrusters for six axes).
        initial_state: ``(x13, x46)`` at t = 0.
        noise: measurement noise, or None.
        delay: control samples between computing an input and applying it.
        label: the controller's name, for failure messages.
        input_bias: a constant input disturbance [N m or N], added to every input the plant
            receives (the ``bias`` scenario), or None.
        actuators: the actuator model between the law and the plant
            (:mod:`flatloops.plants.actuators`; the input bias is added to what it delivers), or None.
        velocity_limits: joint velocity limits [rad/s] on the first entries of x46 where the
            machine stops the run (status ``stopped``, :class:`~flatloops.errors.LimitStop`), or None.
        sensors, estimator: the sensors (:data:`flatloops.parameters.sensors.SENSORS`) and the
            estimator built for this run (:mod:`flatloops.estimators`): the controller then
            receives the estimate from the readings, not the state; None: the state.
        seed: the seed of the sensors' randoms.
        observe_readings: with sensors and no estimator, read the sensors anyway: each instant's
            readings are :attr:`arrivals` after :meth:`observe` (an environment's
            ``observation="sensors"``), while the controller's arguments stay the state.
    """

    def __init__(self, plant: MujocoPlant, reference: Reference, t: np.ndarray, rate: float, n: int,
                 initial_state: tuple[np.ndarray, np.ndarray], noise: Noise | None = None, delay: int = 0,
                 label: str = "controller", input_bias: np.ndarray | None = None, actuators=None,
                 velocity_limits=None, sensors=None, estimator=None, seed: int = 0,
                 observe_readings: bool = False):
        if not (isinstance(delay, int) and delay >= 0):
            raise InvalidParameter(f"delay must be a whole number of samples >= 0, got {delay!r}")
        if len(reference.p) != len(t):
            raise InvalidParameter(f"reference has {len(reference.p)} samples, the run needs {len(t)}")
        self.plant, self.t, self.rate, self.n, self.label = plant, t, float(rate), n, label
        self.inputs = m = len(plant.actuator_index)  #: the inputs (thrusters may outnumber the axes)
        self.steps = len(t) - 1
        self.substeps = plant.set_timestep_for(1.0 / rate)
        self.reference = reference
        plant.reset(*initial_state)
        n_state = len(initial_state[0])
        self._flat = None if n_state == n else slice(0, n)  # the flat output's part of the state
        self._n13, self._n46 = noise.samples(self.steps + 1, n_state) if noise is not None else (None, None)
        self._delay = delay
        self._pending = deque([np.zeros(m)] * delay)
        size = self.steps + 1
        self.x13, self.x46 = np.full((size, n_state), np.nan), np.full((size, n_state), np.nan)
        self.x46_star, self.x46_star_dot, self.e13, self.e46 = (
            np.full((size, n), np.nan) for _ in range(4))
        self.u = np.full((size, m), np.nan)
        self._sample = type(reference)
        self.lyapunov = np.full(size, np.nan)
        self.k = 0  #: the next control instant; also the number of samples recorded
        self.status: str = "ok"
        self.failure: RunFailure | None = None
        self.over = False
        self._measure, self._actuate, self._step = plant.measure, plant.actuate, plant.step
        self.input_bias = None if input_bias is None else np.array(input_bias, float)
        if self.input_bias is not None:
            if self.input_bias.shape != (m,):
                raise InvalidParameter(f"input bias must have {m} entries, got {self.input_bias.shape}")
            actuate, bias = plant.actuate, self.input_bias
            self._actuate = lambda u: actuate(u + bias)
        if actuators is not None:
            stage, biased = actuators.stage(1, m, 1.0 / rate), self._actuate
            self._actuate = lambda u: biased(stage(u[None], slice(None))[0])
        self._velocity_limits = None if velocity_limits is None else np.array(velocity_limits, float)
        self.estimates: dict[str, np.ndarray] = {}
        self._true = self._seen = None
        self._observed = 0
        self.compute = ComputeLog(size)  #: the step times, filled by whoever calls the law
        self.timed = False  #: whether any step was timed (:meth:`run` then gives the times)
        self._sensing = self._estimate = None
        self._sensors = None if sensors is None else {s.name: len(s.reads) for s in sensors}
        self.arrivals = None  #: the readings of the instant last observed, by sensor (observe_readings)
        if sensors is not None and estimator is None and not observe_readings:  # truth: the estimate
            self.est_e13, self.est_e46 = (np.zeros((size, n_state)) for _ in range(2))  # is the state
        if sensors is not None and (estimator is not None or observe_readings):
            from flatloops.sensing.stage import SensingStage

            self._sensing = SensingStage(sensors, self.steps, 1.0 / rate, [seed])
        if observe_readings and estimator is None:
            self._sensors = None  # the readings go to whoever observes; no estimate to measure
        if estimator is not None:
            self._estimate = type(estimator).batch([estimator])
            self._estimator_label = getattr(estimator, "name", "") or type(estimator).__name__
            self.est_e13, self.est_e46 = (np.full((size, n_state), np.nan) for _ in range(2))
            self._commanded = np.zeros((1, m))
            self.readings: dict[str, list] = {s.name: [] for s in sensors}
            self._reading_labels = {s.name: s.labels for s in sensors}

    def observe(self) -> tuple[float, np.ndarray, np.ndarray, Reference]:
        """What the controller is given at the current instant: ``(t, x13, x46, ref)``,
        the state as measured (noisy in the noise scenario), or the estimator's estimate from the
        sensors' readings (under sensing); None when the estimator failed (the episode is over)."""
        k = self._observed = self.k
        xk, dxk = self._true = self._measure()
        ref = self.reference
        if self._sample is Reference:  # Reference(...), without its __new__
            sample = _new(Reference, (ref.p[k], ref.v[k], ref.a[k]))
        else:
            sample = _new(self._sample, tuple(f[k] for f in ref))
        if self._n13 is not None:
            xk, dxk = xk + self._n13[k], dxk + self._n46[k]
        self._seen = dxk
        true13, true46 = self._true  # the sensors read the plant, never a noisy copy of it
        if self._estimate is None and self._sensing is not None:
            self.arrivals = self._sensing.read(k, true13[None], true46[None])
        if self._estimate is not None:
            estimated = self._estimated(k, true13, true46)
            if estimated is None:
                return None
            xk, dxk = estimated
        return self.t[k], xk, dxk, sample

    def _estimated(self, k: int, x13: np.ndarray, x46: np.ndarray):
        """The estimator's ``(x13, x46)`` at instant k from the readings of the true state
        ``(x13, x46)`` (None: it raised or returned no estimate, and the episode is over)."""
        t = self.t[k]
        arrivals = self.arrivals = self._sensing.read(k, x13[None], x46[None])
        for name, a in arrivals.items():
            if a.arrived[0]:
                self.readings[name].append((t, a.time[0], float(a.valid[0]), *a.value[0]))
        try:
            x13_hat, x46_hat, _ = self._estimate.rows(t, arrivals, self._commanded)
            x13_hat, x46_hat = np.asarray(x13_hat, float)[0], np.asarray(x46_hat, float)[0]
            if x13_hat.shape != x13.shape or x46_hat.shape != x46.shape:
                raise ValueError(f"returned x13 of shape {x13_hat.shape} and x46 of shape {x46_hat.shape}; "
                                 f"both must be {x13.shape}")
        except BaseException as exc:
            if users_interrupt(exc):
                raise
            debug.show(exc, f"estimator {self._estimator_label!r} raised at t = {t:.4f} s")
            why = f"estimator {self._estimator_label!r} raised {type(exc).__name__}: {exc}"
            self._fail(ControllerFailure(t, np.concatenate([x13, x46]), why))
            return None
        self.est_e13[k], self.est_e46[k] = x13_hat - x13, x46_hat - x46
        return x13_hat, x46_hat

    def apply(self, out) -> bool:
        """Record the controller's output ``out`` (a :class:`ControlOutput` or the input array)
        at the current instant, hold its input for one period and step the physics. False when
        the episode is over (the last instant, a failure, a divergence)."""
        if type(out) is not ControlOutput:
            out = as_output(out)
        k, u = self.k, out.u
        if u.shape != (self.inputs,):
            return self._bad_shape(u)
        xk, dxk = self._true
        self.x13[k], self.x46[k], self.u[k] = xk, dxk, u
        if self._estimate is not None:
            self._commanded = u[None]
        flat = self._flat
        if out.x46_star is not None:
            self.x46_star[k] = out.x46_star
            self.e46[k] = (self._seen if flat is None else self._seen[flat]) - out.x46_star
        if out.x46_star_dot is not None:
            self.x46_star_dot[k] = out.x46_star_dot
        self.e13[k] = (xk if flat is None else xk[flat]) - self.reference.p[k]
        v = out.lyapunov
        if v is not None:
            self.lyapunov[k] = v
        if out.estimates is not None:
            self._store_estimates(k, out.estimates)
        if out.solver is not None:
            self.compute.solved(k, out.solver)
        self.k = k + 1
        if not ((0.0 if v is None else v) + float(u @ u) < RUNAWAY):
            return self._fail(Divergence(self.t[k], np.concatenate([xk, dxk]), _why(v, u)))
        if self._velocity_limits is not None:
            stop = limit_stop(self.t[k], xk, dxk, self._velocity_limits)
            if stop is not None:
                return self._fail(stop)
        if k == self.steps:
            self.over = True
            return False
        if self._delay:
            self._pending.append(u)
            self._actuate(self._pending.popleft())
        else:
            self._actuate(u)
        if not self._step(self.substeps):
            reason = self.plant.bad_physics() or "MuJoCo reset the simulation (unstable physics)"
            return self._fail(Divergence(self.t[k + 1], np.concatenate([xk, dxk]),
                                         f"{reason} in the control step that began at t = {self.t[k]:.4f} s"))
        return True

    def _store_estimates(self, k: int, estimates: dict) -> None:
        for name, value in estimates.items():
            value = np.asarray(value, dtype=float)
            store = self.estimates.get(name)
            if store is None:
                store = self.estimates[name] = np.full((self.steps + 1, *value.shape), np.nan)
            store[k] = value

    def true_state(self) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """``(k, x13, x46, e13)``: the true state and tracking error at the instant last
        observed, k."""
        k, (x13, x46) = self._observed, self._true
        return k, x13, x46, (x13 if self._flat is None else x13[self._flat]) - self.reference.p[k]

    def controller_raised(self, exc: Exception) -> None:
        """End the episode: the controller raised ``exc`` at the current instant."""
        x = np.concatenate(self._true) if self._true is not None else np.full(2 * self.n, np.nan)
        debug.show(exc, f"controller {self.label!r} raised at t = {self.t[self.k]:.4f} s")
        self._fail(raised(self.t[self.k], x, self.label, exc))

    def interrupt(self) -> None:
        """End the episode: Ctrl-C."""
        self.status, self.over = "interrupted", True

    def time_out(self, limit: float | None) -> None:
        """End the episode: it passed its wall-time limit of ``limit`` [s] at the current instant."""
        x = np.concatenate(self._true) if self._true is not None else np.full(2 * self.n, np.nan)
        self._fail(RunTimeout(self.t[min(self.k, self.steps)], x, timeout_reason(limit)))

    def stopped(self, reason: str, limit: float | None = None) -> None:
        """End the episode from outside its loop (:mod:`flatloops.runner.watch`): ``reason`` is
        "interrupted" or "timeout"."""
        if self.over:
            return
        if reason == "timeout":
            self.time_out(limit)
        else:
            self.interrupt()

    def _bad_shape(self, u: np.ndarray) -> bool:
        what = (f"{self.label!r} returned an input of shape {u.shape}; the system has {self.inputs} inputs, "
                f"shape ({self.inputs},)")
        if self.k == 0:  # before any physics: bad input, not a failed run
            raise InvalidParameter(f"controller {what}")
        return self._fail(ControllerFailure(self.t[self.k], np.concatenate(self._true), what))

    def _fail(self, failure: RunFailure) -> bool:
        self.failure, self.over = failure, True
        self.status = status_of(failure)
        return False

    def run(self) -> Run:
        """The :class:`Run` of the samples recorded so far."""
        s = slice(0, self.k)
        ref = self.reference
        return Run(
            t=self.t[s], x13=self.x13[s], x46=self.x46[s], x13_ref=ref.p[s], x13_ref_dot=ref.v[s],
            x46_star=self.x46_star[s], x46_star_dot=self.x46_star_dot[s], u=self.u[s], e13=self.e13[s],
            e46=self.e46[s], lyapunov=self.lyapunov[s], rate=self.rate, substeps=self.substeps,
            physics_dt=self.plant.timestep, integrator=self.plant.integrator, status=self.status,
            failure=self.failure, estimates={name: v[s] for name, v in self.estimates.items()},
            info={"reading_labels": self._reading_labels} if self._estimate is not None else {},
            u_limits=self.plant.input_limits(), input_bias=self.input_bias,
            compute=self.compute.single(self.k) if self.timed else None,
            est_e13=None if self._sensors is None else self.est_e13[s],
            est_e46=None if self._sensors is None else self.est_e46[s],
            readings=None if self._estimate is None else {
                name: np.array(rows, float).reshape(len(rows), 3 + self._sensors[name])
                for name, rows in self.readings.items()},
        )


def simulate(
    plant: MujocoPlant,
    controller,
    trajectory: Trajectory,
    duration: float = 10.0,
    rate: float = 1000.0,
    initial_state: tuple[np.ndarray, np.ndarray] | None = None,
    noise: Noise | None = None,
    delay: int = 0,
    reference: Reference | None = None,
    label: str | None = None,
    input_bias: np.ndarray | None = None,
    actuators=None,
    velocity_limits=None,
    sensors=None,
    estimator=None,
    seed: int = 0,
) -> Run:
    """Run ``controller`` (anything with ``step(t, x13, x46, ref)``, see
    :mod:`flatloops.controllers.base`) on ``plant`` along ``trajectory`` for ``duration`` [s]
    at ``rate`` [Hz].

    Args:
        initial_state: ``(x13, x46)`` at t = 0; default ``trajectory.initial_state()``.
        noise: measurement noise added to what the controller reads (not to the recorded state).
        delay: control samples between computing an input and applying it (0 for none; the
            first ``delay`` periods hold u = 0).
        reference: ``trajectory`` already sampled at the control instants ``k / rate``, if the
            caller has it (sampling an inverse-kinematics reference is not free).
        label: the controller's name in failure messages (default: its ``name``).
        input_bias: a constant input disturbance added to every applied input, or None.
        actuators, velocity_limits: the machine's actuators and velocity limits (as for
            :class:`~flatloops.runner.sim.Episode`), or None.
        sensors, estimator, seed: the sensors and the estimator between the plant and the
            controller, and the seed of the readings (as for :class:`~flatloops.runner.sim.Episode`).

    ``Run.x13``, ``Run.x46`` and ``Run.e13`` are the true state and error; ``x46_star``,
    ``e46``, ``u`` and ``lyapunov`` are what the controller computed from its measurement
    (NaN where it gave no such diagnostic).
    """
    t = control_times(duration, rate)
    ref = trajectory.sample(t) if reference is None else reference
    x0 = initial_state if initial_state is not None else trajectory.initial_state()
    n = len(ref.p[0])
    episode = Episode(plant, ref, t, rate, n, x0, noise, delay,
                      label or getattr(controller, "name", "") or type(controller).__name__, input_bias,
                      actuators, velocity_limits, sensors, estimator, seed)
    with noting_interrupts():  # the user's Ctrl-C, told from the controller's own raise
        _loop(episode, controller.step)
    return episode.run()


def _loop(episode: Episode, step) -> None:
    """Step ``episode`` with the controller's ``step`` until it is over."""
    observe, apply = episode.observe, episode.apply
    wall, cpu = time.perf_counter, time.thread_time  # read nested: CPU <= wall
    wall_of, cpu_of = episode.compute.wall, episode.compute.cpu
    episode.timed = True
    ticket = WATCH.current  # the run's limits (flatloops.runner.watch)
    ticket.episode, progress, deadline = episode, WATCH.progress, ticket.deadline
    try:
        while True:
            obs = observe()
            if obs is None:  # the estimator failed
                break
            k = episode.k
            w0 = wall()
            progress[0], progress[1] = obs[0], w0
            if w0 > deadline or ticket.stop is not None:
                episode.stopped(ticket.stop or "timeout", ticket.limit)
                break
            c0 = cpu()
            try:
                out = step(*obs)
            except BaseException as exc:
                if users_interrupt(exc):
                    raise
                episode.controller_raised(exc)
                break
            c1 = cpu()
            wall_of[k] = wall() - w0
            cpu_of[k] = c1 - c0
            if ticket.stop is not None:  # asked to stop while in step: record nothing more
                episode.stopped(ticket.stop, ticket.limit)
                break
            if not apply(out):
                break
    except KeyboardInterrupt:
        episode.interrupt()


def status_of(failure: RunFailure) -> str:
    """A run's status after ``failure``."""
    return ("diverged" if isinstance(failure, Divergence) else "timeout" if isinstance(failure, RunTimeout)
            else "stopped" if isinstance(failure, LimitStop)
            else "crashed" if isinstance(failure, ControllerCrash) else "failed")


def raised(t: float, x: np.ndarray, label: str, exc: BaseException) -> RunFailure:
    """The failure of a run whose controller ``label`` raised ``exc`` at ``t`` [s], state ``x``: a
    controller in another process that was lost ends it as crashed or timed out, any other
    exception as failed."""
    if isinstance(exc, ControllerLost):
        return (RunTimeout if exc.how == "timeout" else ControllerCrash)(t, x, f"{label!r}: {exc}")
    return ControllerFailure(t, x, f"{label!r} raised {type(exc).__name__}: {exc}")


def limit_stop(t: float, x13: np.ndarray, x46: np.ndarray, limits: np.ndarray) -> LimitStop | None:
    """The stop of a machine whose joint velocities ``x46`` [rad/s] (true, at time ``t`` [s])
    passed ``limits`` [rad/s], or None: the first joint past its limit is named."""
    speed = np.abs(x46[: len(limits)])
    if not (speed > limits).any():
        return None
    i = int(np.argmax(speed > limits))
    return LimitStop(t, np.concatenate([x13, x46]),
                     f"joint {i + 1} reached {x46[i]:.4g} rad/s, beyond its velocity limit of "
                     f"{limits[i]:g} rad/s (the robot stops, as the real one does)")


def timeout_reason(limit: float | None) -> str:
    """The words of a run past its wall-time limit of ``limit`` [s]."""
    given = "its wall-time limit" if limit is None else f"its wall-time limit of {limit:g} s"
    return f"the run passed {given}"


def _why(lyapunov: float | None, u: np.ndarray) -> str:
    if not np.all(np.isfinite(u)):
        return f"control input is not finite (u = {np.array2string(u, precision=3)})"
    if lyapunov is None:
        return f"control input ran away (|u| = {np.linalg.norm(u):.3g})"
    if not math.isfinite(lyapunov):
        return "tracking error is not finite (V = nan or inf)"
    if lyapunov >= RUNAWAY / 2:
        return f"tracking error ran away (V = {lyapunov:.3g} >= {RUNAWAY / 2:.0e})"
    return f"control input ran away (|u| = {np.linalg.norm(u):.3g})"
