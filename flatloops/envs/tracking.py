r"""A benchmark case as a Gymnasium environment: the same plant, physics step, zero-order
hold, scenarios and seeds as ``python -m bench``, stepped by an agent.

``gymnasium.make("flatloops/Arm-v0", trajectory=3, scenario="mismatch", seed=0)`` (likewise
``AUV-v0``, ``UR5-v0``, ``Panda-v0``) builds :class:`TrackingEnv`. It is the benchmark, not a
copy of it: both step :class:`flatloops.runner.sim.Episode`, so driving the environment with a
flatloops controller gives the benchmark's metrics for that case (a test holds them equal).

Spaces, for a system with n inputs:

- action: the input u, one entry per actuator (n; the ROV: its 8 thrusters) [N m or N], a
  ``Box`` at the plant's actuator limits (MuJoCo's ctrlrange; unbounded where the plant has none,
  as the nominal arm and AUV; half the effort
  limits under ``saturation``). MuJoCo clamps to the limits, as in the benchmark.
- observation, float64: ``[x13, x46, p, v, a]`` (5n values), the *measured* state (noisy in
  the noise scenario) and the reference :math:`x_{13}^d, \dot x_{13}^d, \ddot x_{13}^d` at
  that instant; for the elastic-joint arm (``FlexArm-v0``, ``FlexArmStiff-v0``) the state is
  (q, theta), (q', theta') and the reference adds its jerk and snap: ``[x13, x46, p, v, a, j, s]``
  (12 + 15 values).

One episode is one run: ``duration * rate + 1`` control instants :math:`t_k = k T`. The action
given at instant k is held for :math:`[t_k, t_{k+1})`; the one given at the last instant is
recorded but not applied (the benchmark's convention), and that step returns
``truncated=True``. ``terminated=True`` when the run diverged (non-finite or runaway input, or
MuJoCo found the physics unstable).

Reward of the step taken at :math:`t_k`: :math:`r_k = -(|e_{13}(t_k)|^2 + w\,|u_k|^2)`, the true
tracking error at the instant the action was chosen and its effort, with ``effort_weight`` w
(default 1e-6, which keeps the effort a small part for torques of a few N m).

``info``: ``t`` [s] of the next observation, the true ``x13``, ``x46`` and ``e13`` there, and
``status``; on the last step also ``metrics`` (the benchmark's, as a dict) and ``failure``.

What the machine measures (docs/sensing.md): under the ``sensing`` scenario the state in the
observation is an estimator's estimate from the sensors' readings (``estimator``: a name or class,
default ``truth``, the true state); ``observation="sensors"`` observes the readings themselves
instead of any state, a partially observed version of every task (the ``sensing`` scenario is then
added if absent): ``[readings, p, v, a]`` (:mod:`flatloops.envs.readings`).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flatloops.controllers import ControlOutput, Setup
from flatloops.envs.readings import ReadingsObservation
from flatloops.errors import InvalidParameter
from flatloops.estimators import resolve_estimator
from flatloops.method.gains import Gains
from flatloops.runner.case import DEFAULT_RATE, prepare_case
from flatloops.runner.metrics import compute_metrics
from flatloops.runner.sim import TERMINAL, Episode, Noise
from flatloops.scenarios import parse_scenario
from flatloops.systems import SYSTEMS

#: what an environment may observe: the state (or its estimate), or the sensors' readings
OBSERVATIONS = ("state", "sensors")


class TrackingEnv(gym.Env):
    """One benchmark case as an environment (see the module docstring).

    Args:
        system: ``arm``, ``auv``, ``ur5`` or ``panda``.
        trajectory: its trajectory number (1-8).
        scenario: a scenario name, or several composed (``"mismatch+noise"``, or a tuple of
            names), as in the benchmark (``"mismatch,noise"`` is refused: an episode has one).
        seed: the noise seed of the first episode (the benchmark's ``--seed``); a seed given to
            :meth:`reset` replaces it.
        duration: episode length [s] (default: the system's).
        rate: control rate [Hz] (a scenario such as ``slow`` replaces it).
        effort_weight: w in the reward.
        render_mode: ``"rgb_array"``: :meth:`render` returns the plant drawn by MuJoCo's
            renderer (:class:`~flatloops.runner.render.PlantRenderer`, with the reference
            marked), ``width`` x ``height`` pixels; None: no rendering.
        estimator: under sensing, what makes the observed state from the readings (a built-in
            name, ``module:attribute`` or a class; default truth); built fresh each episode.
        observation: ``"state"`` (the state, or its estimate) or ``"sensors"`` (the readings).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, system: str = "arm", trajectory: int = 3, scenario="nominal", seed: int = 0,
                 duration: float | None = None, rate: float = DEFAULT_RATE, effort_weight: float = 1e-6,
                 render_mode: str | None = None, width: int = 480, height: int = 360, estimator=None,
                 observation: str = "state"):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise InvalidParameter(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                                   f"got {render_mode!r}")
        self.render_mode, self._frame_size, self._renderer = render_mode, (width, height), None
        self.system = SYSTEMS.get(system)
        if not (isinstance(seed, (int, np.integer)) and seed >= 0):
            raise InvalidParameter(f"seed must be a whole number >= 0, got {seed!r}")
        if not (np.isfinite(effort_weight) and effort_weight >= 0):
            raise InvalidParameter(f"effort_weight must be finite and >= 0, got {effort_weight!r}")
        text = scenario if isinstance(scenario, str) else "+".join(scenario)
        self.scenarios = parse_scenario(text)  # one scenario, composed with '+'
        if observation not in OBSERVATIONS:
            raise InvalidParameter(f"observation {observation!r} is not allowed: it must be one of "
                                   f"{', '.join(OBSERVATIONS)}")
        self.observation = observation
        if observation == "sensors" and "sensing" not in self.scenarios:
            self.scenarios = (*self.scenarios, "sensing")
        self.estimator = resolve_estimator(estimator)
        self.estimator.check_system(self.system.name)
        if observation == "sensors" and not self.estimator.truth:
            raise InvalidParameter(f"estimator {self.estimator.label!r} with observation='sensors': the "
                                   "agent observes the readings themselves; give no estimator")
        if not self.estimator.truth and "sensing" not in self.scenarios:
            raise InvalidParameter(f"estimator {self.estimator.label!r} needs the sensors' readings: add the "
                                   "sensing scenario (scenario='sensing', composable)")
        self._episode_seed = int(seed) if isinstance(seed, (int, np.integer)) else 0

        self.case = prepare_case(self.system, trajectory, duration, rate, self.scenarios, int(seed))
        self.seed, self.effort_weight = int(seed), float(effort_weight)
        n = self.system.n
        limits = self.case.plant.input_limits()
        self.action_space = spaces.Box(-limits, limits, shape=(len(limits),), dtype=np.float64)
        n_state = len(self.case.trajectory.initial_state()[0])
        self.readings = None
        if observation == "sensors":
            self.readings = ReadingsObservation(self.case.sensors, 1)
            size = self.readings.size + len(self.case.reference) * n
        else:
            size = 2 * n_state + len(self.case.reference) * n  # state halves, reference and derivatives
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float64)
        self.episode: Episode | None = None
        self._first = True
        self._last = None

    def controller_setup(self, gains: Gains | None = None, match: bool = True) -> Setup:
        """What a flatloops controller is given to drive this environment (nominal model,
        the system's default gains unless ``gains``), as the benchmark gives it."""
        sys_ = self.system
        return self.case.setup(gains or sys_.default_gains(), match)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.begin(self.next_noise(seed))
        return self._observe(), self._info()

    def begin(self, noise: Noise | None) -> Episode:
        """Begin an episode of this case with the measurement noise ``noise`` (the plant reset
        to the trajectory's start): what :meth:`reset` steps from."""
        case = self.case
        self.episode = Episode(case.plant, case.reference, case.t, case.rate, self.system.n,
                               case.trajectory.initial_state(), noise, case.delay, label="agent",
                               input_bias=case.input_bias, actuators=case.actuators,
                               velocity_limits=case.velocity_limits, sensors=case.sensors,
                               estimator=self.build_estimator(), seed=self._episode_seed,
                               observe_readings=self.readings is not None)
        if self.readings is not None:
            self.readings.reset(slice(None))
        return self.episode

    def build_estimator(self):
        """A fresh estimator for the next episode (None: the state, or the readings, as they are)."""
        if self.estimator.truth or self.case.sensors is None:
            return None
        return self.estimator.build(self.case.estimator_setup(None))

    def next_noise(self, seed: int | None = None) -> Noise | None:
        """The measurement noise of the episode a reset with ``seed`` begins (Gymnasium's seeding
        of ``np_random`` included): the noise seed is ``seed`` if given, else the
        constructor's for the first episode, else drawn from ``np_random``. None when the
        scenario has no noise. (The vector environment begins its copies' episodes with it.)"""
        super().reset(seed=seed)
        if seed is not None:
            noise_seed = int(seed)
        elif self._first:
            noise_seed = self.seed
        else:
            noise_seed = int(self.np_random.integers(2**31))
        self._first = False
        self._episode_seed = noise_seed  # the sensors' seed too
        return Noise(*self.case.noise_std, seed=noise_seed) if self.case.noise_std else None

    def reward(self, e13: np.ndarray, u: np.ndarray) -> float:
        """:math:`-(|e_{13}|^2 + w |u|^2)`: the reward of an action ``u`` taken with the true
        tracking error ``e13``."""
        return -(float(e13 @ e13) + self.effort_weight * float(u @ u))

    def step(self, action):
        episode = self.episode
        if episode is None or episode.over:
            raise RuntimeError("the episode is over (or never began): call reset()")
        k = episode.k
        u = np.asarray(action, dtype=np.float64)
        going = episode.apply(ControlOutput(u))
        reward = self.reward(episode.e13[k], u)
        obs = self._observe() if going else self._last
        going = going and not episode.over  # the estimator may fail at the next instant
        terminated = episode.status in TERMINAL
        truncated = not going and not terminated
        info = self._info()
        if not going:
            run = episode.run()
            info["metrics"] = compute_metrics(run, self.system.steady_after).as_dict()
            info["failure"] = str(run.failure) if run.failure else None
        return obs, reward, terminated, truncated, info

    def _observe(self) -> np.ndarray:
        observed = self.episode.observe()
        if observed is None:  # the estimator failed: the episode is over
            if self._last is None:
                self._last = np.zeros(self.observation_space.shape)
            return self._last
        t, x13, x46, ref = observed
        if self.readings is not None:
            self._last = np.concatenate([self.readings.update(t, self.episode.arrivals)[0], *ref])
        else:
            self._last = np.concatenate([x13, x46, *ref])
        return self._last

    def _info(self) -> dict:
        k, x13, x46, e13 = self.episode.true_state()
        return {"t": float(self.case.t[k]), "x13": x13, "x46": x46, "e13": e13,
                "status": self.episode.status}

    def render(self):
        """The current state as an RGB image (height, width, 3), uint8, the reference marked;
        None unless ``render_mode="rgb_array"``. Needs an OpenGL context (``MUJOCO_GL=egl`` on a
        machine without a display)."""
        if self.render_mode is None:
            return None
        if self.episode is None:
            raise RuntimeError("render() before reset(): there is no state to draw")
        return self.draw(self.episode.true_state()[0])

    def draw(self, k: int):
        """The plant's current state with the reference of control instant ``k`` marked, as an
        RGB image (what :meth:`render` returns)."""
        if self._renderer is None:
            from flatloops.runner.render import PlantRenderer

            self._renderer = PlantRenderer(self.case.plant, *self._frame_size)
        renderer = self._renderer
        return renderer.frame(renderer.reference_point(self.case.reference.p[k]))

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.case.plant.close()
        super().close()
