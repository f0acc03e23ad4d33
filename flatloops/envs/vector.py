r"""Many benchmark cases as one Gymnasium vector environment, stepped on the batched path.

``gymnasium.make_vec("flatloops/Arm-v0", num_envs=16, vectorization_mode="vector_entry_point",
trajectory=[1, 2, 3, 4] * 4, scenario="noise", seed=0)`` builds :class:`TrackingVectorEnv`:
``num_envs`` copies of :class:`~flatloops.envs.tracking.TrackingEnv`, each with its own
trajectory, scenario and seed (a value for all, or a sequence of one per copy), whose physics
steps in :class:`mujoco.batch.Batch` (:mod:`flatloops.runner.batch`, MuJoCo's C threads)
instead of one copy at a time through Python.

It is the single environment N times, to the bit: each copy's observations, rewards,
terminations, truncations and ``info`` equal those of a :class:`TrackingEnv` of its case
driven with the same actions (tested against Gymnasium's own ``SyncVectorEnv`` of single
environments, on every system, noise and autoreset included). Autoreset is Gymnasium's default,
``NEXT_STEP``: the ``step`` after a copy's episode ended resets that copy (its action is
ignored; reward 0, no flags) and returns the first observation of its next episode. A seed
given to :meth:`TrackingVectorEnv.reset` is ``seed + i`` for copy i (or a list of one per copy),
as in ``SyncVectorEnv``.

The copies share the control instants (duration and rate) and the input delay, as a batch must:
scenarios that change them (``slow``) go in all copies or none. Copies whose episodes begin at
the same step and whose MuJoCo models have one state shape step as one batch; a copy reset on
its own (after a divergence) steps in a batch of its own, and copies that cannot be batched
(a passive callback in Python, when the C callbacks cannot be compiled) step one by one through
their own environment.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flatloops.controllers import ControlOutput
from flatloops.envs.readings import ReadingsObservation
from flatloops.envs.tracking import TrackingEnv
from flatloops.errors import InvalidParameter
from flatloops.method.columns import squared_norm
from flatloops.runner.batch import BatchEpisode, batchable, state_shape
from flatloops.runner.case import DEFAULT_RATE
from flatloops.runner.metrics import compute_metrics
from flatloops.runner.sim import TERMINAL


def _per_copy(value, num_envs: int, name: str, scalar: type | tuple) -> list:
    """``value`` for every copy: one value for all, or a sequence of ``num_envs``."""
    if isinstance(value, scalar):
        return [value] * num_envs
    values = list(value)
    if len(values) != num_envs:
        raise InvalidParameter(f"{name} must be one value or {num_envs} (one per copy), got {len(values)}")
    return values


class TrackingVectorEnv(VectorEnv):
    """``num_envs`` benchmark cases stepped together (see the module docstring).

    Args:
        num_envs: the number of copies, >= 1.
        system: the system's name (every copy's).
        trajectory: a trajectory number, or one per copy.
        scenario: a scenario (``"mismatch+noise"``), or one per copy.
        seed: the noise seed of each copy's first episode: one number (copy i gets
            ``seed + i``) or one per copy.
        duration, rate, effort_weight: as :class:`~flatloops.envs.tracking.TrackingEnv`'s.
        nthread: MuJoCo's threads for the batch's physics (1: this thread).
        render_mode, width, height: as the single environment's; :meth:`render` returns one
            frame per copy.
        estimator, observation: as the single environment's, one for every copy (a built-in
            estimator batches over the copies; another steps them one by one).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, num_envs: int = 1, system: str = "arm", trajectory=3, scenario="nominal", seed=0,
                 duration: float | None = None, rate: float = DEFAULT_RATE, effort_weight: float = 1e-6,
                 nthread: int = 1, render_mode: str | None = None, width: int = 480, height: int = 360,
                 estimator=None, observation: str = "state"):
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise InvalidParameter(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        if not (isinstance(nthread, (int, np.integer)) and nthread >= 1):
            raise InvalidParameter(f"nthread must be a whole number >= 1, got {nthread!r}")
        trajectories = _per_copy(trajectory, num_envs, "trajectory", (int, np.integer))
        scenarios = _per_copy(scenario, num_envs, "scenario", str)
        if isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(num_envs)]
        else:
            seeds = _per_copy(seed, num_envs, "seed", ())
        self.envs = [TrackingEnv(system, traj, scen, s, duration, rate, effort_weight, render_mode, width,
                                 height, estimator, observation)
                     for traj, scen, s in zip(trajectories, scenarios, seeds, strict=True)]
        self.render_mode = render_mode
        try:
            self._check_alike(scenarios)
        except BaseException:  # refused: the copies' plants (an AUV's callback) are released
            for env in self.envs:
                env.close()
            raise
        self.num_envs = int(num_envs)
        self.nthread = int(nthread)
        self.system = self.envs[0].system
        self.single_observation_space = self.envs[0].observation_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        lows = np.stack([env.action_space.low for env in self.envs])
        highs = np.stack([env.action_space.high for env in self.envs])
        #: the widest of the copies' action boxes (they differ where a copy saturates)
        self.single_action_space = spaces.Box(lows.min(axis=0), highs.max(axis=0), dtype=np.float64)
        self.action_space = spaces.Box(lows, highs, dtype=np.float64)  # each copy's own box, a row each
        self._obs = np.zeros(self.observation_space.shape, dtype=np.float64)
        self._groups: list[_Group] = []
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def _check_alike(self, scenarios) -> None:
        """Refuse copies that cannot step together (other control instants, delay or actuators)."""
        first = self.envs[0].case
        for i, env in enumerate(self.envs):
            case = env.case
            same = np.array_equal(case.t, first.t) and case.rate == first.rate and case.delay == first.delay
            if not same:
                raise InvalidParameter(
                    f"copy {i} ({scenarios[i]!r}) has other control instants or delay than copy 0 "
                    f"({scenarios[0]!r}): the copies of a vector environment step together, so a scenario "
                    "that sets the rate (slow) must be in all of them or none")
            if case.sensors != first.sensors:
                raise InvalidParameter(
                    f"copy {i} ({scenarios[i]!r}) has other sensors than copy 0 ({scenarios[0]!r}): the "
                    "copies of a vector environment share one sensor table, so the sensing scenario must be "
                    "in all of them or none")
            if (case.actuators, case.velocity_limits) != (first.actuators, first.velocity_limits):
                raise InvalidParameter(
                    f"copy {i} ({scenarios[i]!r}) has other actuators than copy 0 ({scenarios[0]!r}): the "
                    "copies of a vector environment share one actuator model, so a scenario that sets it "
                    "(actuators, real) must be in all of them or none")

    # -- Gymnasium's API ---------------------------------------------------------------------
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Begin every copy's episode; ``seed``: None, ``seed + i`` for copy i, or one per copy."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InvalidParameter(f"reset needs one seed per copy ({self.num_envs}), got {len(seeds)}")
        self._groups = []
        infos = self._begin(list(range(self.num_envs)), seeds, {})
        self._autoreset[:] = False
        return self._obs.copy(), infos

    def step(self, actions):
        """One control instant of every copy (a row of ``actions`` each); copies whose episode
        ended at the previous step begin their next one instead."""
        actions = np.asarray(actions, dtype=np.float64)
        if actions.shape != self.action_space.shape:
            raise InvalidParameter(f"actions must have shape {self.action_space.shape} (copies, inputs), "
                                   f"got {actions.shape}")
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos: dict = {}
        restarting = np.flatnonzero(self._autoreset).tolist()
        for group in list(self._groups):
            rows, *outcome = group.step(self, actions, infos)
            rewards[rows], terminated[rows], truncated[rows] = outcome
        self._groups = [g for g in self._groups if g.running]
        if restarting:
            infos = self._begin(restarting, [None] * len(restarting), infos)
        self._autoreset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    def render(self):
        """One frame per copy (a tuple), as each copy's single environment draws it; None
        unless ``render_mode="rgb_array"``."""
        if self.render_mode is None:
            return None
        instants = {}
        for group in self._groups:
            instants.update(group.sync())
        return tuple(env.draw(instants.get(i, env.episode.true_state()[0] if env.episode else 0))
                     for i, env in enumerate(self.envs))

    def close_extras(self, **kwargs):
        """Close every copy's plant."""
        for env in self.envs:
            env.close()

    # -- the copies' episodes ----------------------------------------------------------------
    def _begin(self, copies: list[int], seeds: list[int | None], infos: dict) -> dict:
        """Begin the episodes of ``copies``; they step together where they can (one state shape,
        no Python callback). Their first observations go into ``self._obs``, their infos into
        ``infos``."""
        noises = {i: self.envs[i].next_noise(s) for i, s in zip(copies, seeds, strict=True)}
        by_shape: dict[tuple, list[int]] = {}
        for i in copies:
            by_shape.setdefault(state_shape(self.envs[i].case.plant.model), []).append(i)
        estimator = self.envs[0].estimator
        columns = estimator.truth or bool(estimator.factory.__dict__.get("columns", False))
        for members in by_shape.values():
            plants = [self.envs[i].case.plant for i in members]
            group = (_Batch if batchable(plants) and columns else _OneByOne)(self, members, noises)
            self._groups.append(group)
            infos = group.observe(self, infos)
        return infos


def _put(vec: VectorEnv, infos: dict, key: str, rows: np.ndarray, values) -> None:
    """``infos[key][rows] = values`` with its mask ``infos["_" + key]``, arrays as Gymnasium's
    ``VectorEnv._add_info`` makes them (a number: shape (copies,); an array: (copies, *shape);
    anything else: an object array), for many copies at once."""
    if key not in infos:
        if isinstance(values, np.ndarray) and values.dtype != object:
            infos[key] = np.zeros((vec.num_envs, *values.shape[1:]), dtype=values.dtype)
        else:
            infos[key] = np.full(vec.num_envs, fill_value=None, dtype=object)
        infos["_" + key] = np.zeros(vec.num_envs, dtype=np.bool_)
    infos[key][rows] = values
    infos["_" + key][rows] = True


class _Group:
    """Copies whose episodes began together."""

    running = True

    def step(self, vec: TrackingVectorEnv, actions: np.ndarray, infos: dict) -> tuple:
        """Step the running copies: ``(copies, rewards, terminated, truncated)``, arrays of one
        entry per copy stepped; their infos added to ``infos``."""
        raise NotImplementedError

    def observe(self, vec: TrackingVectorEnv, infos: dict) -> dict:
        """Write the running copies' observations into ``vec._obs`` and their infos into
        ``infos``; return ``infos``."""
        raise NotImplementedError

    def sync(self) -> dict[int, int]:
        """Bring each copy's state into its plant's ``MjData`` (for drawing); return the copies'
        instants last observed (those the group does not step through their own environment)."""
        return {}


class _OneByOne(_Group):
    """Copies stepped through their own :class:`TrackingEnv` (the single environment itself)."""

    def __init__(self, vec: TrackingVectorEnv, members: list[int], noises: dict):
        self.members = list(members)
        for i in self.members:
            vec.envs[i].begin(noises[i])

    def observe(self, vec, infos):
        for i in self.members:
            vec._obs[i] = vec.envs[i]._observe()
            infos = vec._add_info(infos, vec.envs[i]._info(), i)
        return infos

    def step(self, vec, actions, infos):
        rows, out = list(self.members), []
        for i in rows:
            obs, reward, term, trunc, info = vec.envs[i].step(actions[i])
            vec._obs[i] = obs
            out.append((reward, term, trunc))
            infos = vec._add_info(infos, info, i)
            if term or trunc:
                self.members.remove(i)
        self.running = bool(self.members)
        rewards, terminated, truncated = (np.array(column) for column in zip(*out, strict=True))
        return np.array(rows, int), rewards.astype(float), terminated.astype(bool), truncated.astype(bool)


class _Batch(_Group):
    """Copies stepped as one :class:`~flatloops.runner.batch.BatchEpisode`."""

    def __init__(self, vec: TrackingVectorEnv, members: list[int], noises: dict):
        self.members = np.array(members)
        cases = [vec.envs[i].case for i in members]
        first = cases[0]
        self.episode = BatchEpisode([c.plant for c in cases], [c.reference for c in cases], first.t,
                                    first.rate, vec.system.n, [c.trajectory.initial_state() for c in cases],
                                    [noises[i] for i in members], first.delay, ["agent"] * len(members),
                                    [c.input_bias for c in cases], nthread=vec.nthread, keep_states=True,
                                    whole_data=vec.render_mode is not None, actuators=first.actuators,
                                    velocity_limits=first.velocity_limits, sensors=first.sensors,
                                    estimators=self._estimators(vec, members),
                                    seeds=[vec.envs[i]._episode_seed for i in members],
                                    observe_readings=vec.envs[members[0]].readings is not None)
        self.readings = None
        if vec.envs[members[0]].readings is not None:
            self.readings = ReadingsObservation(first.sensors, len(members))
        self._flat = slice(0, vec.system.n)
        self._effort_weight = vec.envs[members[0]].effort_weight  # one for every copy (the constructor's)
        self._every = bool(np.array_equal(self.members, np.arange(vec.num_envs)))  # the group of all copies

    @staticmethod
    def _estimators(vec: TrackingVectorEnv, members) -> list | None:
        """Each copy's estimator for this episode (None: truth, or the readings observed)."""
        built = [vec.envs[i].build_estimator() for i in members]
        return None if built[0] is None else built

    def _rewards(self, e13: np.ndarray, u: np.ndarray) -> np.ndarray:
        """:meth:`TrackingEnv.reward <flatloops.envs.tracking.TrackingEnv.reward>` of every row of
        ``e13`` and ``u`` at once, its very operations (``squared_norm`` per row is the BLAS dot
        of ``e13 @ e13``): the test of every copy against its single environment holds it to them."""
        return -(squared_norm(e13.T) + self._effort_weight * squared_norm(u.T))

    def sync(self):
        episode = self.episode
        episode.sync_plants()
        observed = episode.k if len(episode.active) else episode.k - 1
        return {int(i): observed for i in self.members}

    def observe(self, vec, infos):
        episode = self.episode
        t, x13, x46, ref = episode.observe()
        true13, true46 = episode._true
        rows = self.members[episode.active]
        if self.readings is not None:
            seen = self.readings.update(t, episode.arrivals, episode.active)
            vec._obs[rows] = np.concatenate([seen, *ref], axis=1)
        else:
            vec._obs[rows] = np.concatenate([x13, x46, *ref], axis=1)
        values = {"t": np.full(len(rows), float(t)), "x13": true13, "x46": true46,
                  "e13": true13[:, self._flat] - ref[0], "status": np.full(len(rows), "ok", dtype=object)}
        if not infos and self._every and len(rows) == vec.num_envs:  # every copy, in order: what
            for key, value in values.items():  # _put makes, its fresh arrays at once
                infos[key] = value if key in ("t", "e13", "status") else value.copy()
                infos["_" + key] = np.ones(vec.num_envs, dtype=np.bool_)
            return infos
        for key, value in values.items():
            _put(vec, infos, key, rows, value)
        return infos

    def step(self, vec, actions, infos):
        episode = self.episode
        running = episode.active.copy()
        k = episode.k
        rows = self.members[running]
        u = actions[rows]
        going = episode.apply(ControlOutput(u))
        if going:
            infos = self.observe(vec, infos)
        rewards = self._rewards(episode.e13[running, k], u)
        terminated, truncated = np.zeros(len(running), bool), np.zeros(len(running), bool)
        ended_any = len(episode.active) < len(running)
        still = set(episode.active.tolist()) if ended_any else ()
        for j, local in enumerate(running.tolist() if ended_any else ()):
            if local in still:
                continue
            i = int(self.members[local])
            env = vec.envs[i]
            status = episode.status[local]
            terminated[j] = term = status in TERMINAL
            truncated[j] = not term
            # the info of the instant last observed, and the benchmark's metrics
            x13, x46 = episode.x13[local, k].copy(), episode.x46[local, k].copy()
            p = episode._ref_fields[0][k, episode._ref_of[local]]
            run = episode.run(local)
            info = {"t": float(episode.t[k]), "x13": x13, "x46": x46, "e13": x13[self._flat] - p,
                    "status": status,
                    "metrics": compute_metrics(run, env.system.steady_after).as_dict(),
                    "failure": str(run.failure) if run.failure else None}
            infos = vec._add_info(infos, info, i)
        self.running = bool(len(episode.active))
        return rows, rewards, terminated, truncated
