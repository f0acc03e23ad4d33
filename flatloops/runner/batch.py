r"""Many closed-loop runs of one system at once: the physics of every copy in
:class:`mujoco.batch.Batch`, the controllers called once per control instant for all copies.

:func:`simulate_batch` is :func:`flatloops.runner.sim.simulate` for a list of runs that share the
control instants (duration and rate), the delay and the state's layout, each with its own
plant (its own model: mismatch, saturation, disturbances; models of different data layouts step
in one physics batch per layout), reference, initial state, noise, input bias and controller.
Copy i's :class:`~flatloops.runner.sim.Run` is **bitwise equal** to the one
``simulate`` returns for the same run (tested on every system, controller and scenario):

- the physics: each copy is its row of integration state in the batch (loaded into one
  ``MjData`` per thread for its step and saved back, :data:`PERSISTENT`; MuJoCo's batch is
  bit-identical to a loop over one ``MjData`` per copy) on its plant's own ``MjModel``
  (copies whose models are bitwise equal share one; models that differ only in fields MuJoCo
  can give per copy are one model with those fields expanded: :mod:`flatloops.runner.batch_models`),
  started from the state the plant's ``reset`` gives, so that
  MuJoCo's ``mj_step`` sees the same inputs as in a single run;
- the loop: measurement (:meth:`~flatloops.plants.base.MujocoPlant.measure_rows`), noise, delay,
  input bias, the held disturbance, the divergence checks and the records are the
  :class:`~flatloops.runner.sim.Episode`'s, elementwise over a leading copies axis;
- the controllers: a class whose :meth:`~flatloops.controllers.Controller.batch` returns a
  vectorised form is called once for all copies (every built-in:
  :mod:`flatloops.controllers.vectorised`); any other is called copy by copy, each copy's own
  object, exactly as a single run calls it.

A copy whose run ends (divergence, a controller raising) stops stepping; the others go on.
Only what the metrics need is kept unless ``keep_states``: ``e13``, ``e46``, ``u`` and V (the
measured states, setpoints and estimates only with it, for recordings), so that a batch of 64
40-s AUV runs holds about 200 MB.

The C threads of the batch cannot run a Python passive callback: :func:`batchable` says
whether a set of plants can be batched (no Python callback registered in the process); the
callers run the others one by one.
"""

from __future__ import annotations

import contextlib
import time
from functools import partial

import mujoco
import mujoco.batch
import numpy as np

from flatloops.controllers.output import ControlOutput, as_output
from flatloops.controllers.vectorised import ColumnsMismatch, LoopedBatch
from flatloops.errors import ControllerFailure, Divergence, InvalidParameter, RunFailure
from flatloops.plants import callbacks
from flatloops.plants.base import MujocoPlant
from flatloops.runner.batch_models import batch_models
from flatloops.runner.episode_kernel import episode_kernel
from flatloops.runner.sim import RUNAWAY, Noise, Run, _why, limit_stop, raised, status_of
from flatloops.runner.watch import WATCH, OverTime
from flatloops.trajectories.base import Reference
from flatloops.util import debug
from flatloops.util.compute_time import ComputeLog
from flatloops.util.interrupts import noting_interrupts, users_interrupt

#: MjData fields a copy's state is carried in from its plant's reset
STATE_FIELDS = ("time", "qpos", "qvel", "act", "qacc_warmstart", "ctrl", "qfrc_applied", "xfrc_applied")
#: whether the batch keeps an ``MjData`` per copy (``BatchEpisode(whole_data=True)`` asks for
#: it: the vector environment draws its frames from each plant's whole data, as a single run
#: leaves it). False: one ``MjData`` per thread serves every copy (its state row loaded, stepped,
#: saved back; MuJoCo's batch is bit-identical to a loop over one ``MjData`` per copy), so an
#: instant's physics touches a few hundred bytes of each copy besides its model rather than a
#: whole ``MjData``, and the law's and the records' arrays stay in the cache: a 64-copy arm
#: sweep task (2 s) measured 0.90x the time of the persistent batch (pairwise median of 10
#: alternated runs in one process, rows equal). Only the state is carried between steps, and
#: the state (``STATE_FIELDS``) and MuJoCo's warnings are all the episode reads.
PERSISTENT = False
#: |u|_inf and V below these cannot reach RUNAWAY (n <= 9 axes): the exact check is skipped
_SAFE_U, _SAFE_V = 1e7, 1e15


def batchable(plants) -> bool:
    """Whether ``plants`` can step in one :class:`BatchEpisode`: no Python passive callback in
    the process (C ones run in the batch's threads) and one state shape (:func:`state_shape`)."""
    if callbacks.python_callbacks():
        return False
    first = plants[0].model
    return all(state_shape(p.model) == state_shape(first) for p in plants)


def state_shape(model: mujoco.MjModel) -> tuple:
    """What copies stepped in one episode must share: the sizes of ``qpos``, ``qvel``, ``ctrl``
    and ``act`` (their data layouts may differ: one physics batch per layout)."""
    return model.nq, model.nv, model.nu, model.na


def layout(model: mujoco.MjModel) -> tuple:
    """What makes two models' ``MjData`` alike (``Batch.set_models`` needs one layout)."""
    names = ("nq", "nv", "nu", "na", "nbody", "njnt", "ngeom", "nsite", "nmocap", "nuserdata",
             "nsensordata", "neq", "ntendon", "nplugin", "nhistory")
    return tuple(getattr(model, name, 0) for name in names)


def _index(rows: np.ndarray):
    """``rows`` (sorted copy numbers) as an index: a slice where they are contiguous (basic
    indexing: views, no gather), else the array."""
    if len(rows) and rows[-1] - rows[0] + 1 == len(rows):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


class _Physics:
    """One :class:`mujoco.batch.Batch` over the copies of one data layout (a batch needs one),
    with the views of its state that the episode reads and writes every instant."""

    def __init__(self, plants: list[MujocoPlant], rows: np.ndarray, states, nthread: int, persistent: bool):
        self.rows = rows  #: the copies it steps, sorted
        self.index = _index(rows)  #: the same, as an index into the copies axis
        models = batch_models([p.model for p in plants])  # shared, expanded or per copy
        model = models.base
        self.batch = mujoco.batch.Batch(model, len(rows), nthread=nthread, persistent=persistent)
        models.load(self.batch)
        views = {f: self.batch.bind(f) for f in STATE_FIELDS}
        # each plant reset as a single run resets it, in its own data where the batch keeps
        # whole datas, else in one scratch data of this layout (no MjData made per plant)
        scratch = None if persistent else mujoco.MjData(model)
        for i, (plant, state) in enumerate(zip(plants, states, strict=True)):
            with contextlib.nullcontext(plant.data) if persistent else plant.lent_data(scratch) as data:
                plant.reset(*state)
                for f in STATE_FIELDS:
                    views[f][i] = getattr(data, f)
        self.batch.forward()
        self.time, self.qpos, self.qvel = views["time"], views["qpos"], views["qvel"]
        self.ctrl, self.qfrc = views["ctrl"], views["qfrc_applied"]


class BatchEpisode:
    """The runs of :func:`simulate_batch`, stepped one control instant at a time (the
    :class:`~flatloops.runner.sim.Episode` of many copies; arguments as there, one per copy).

    Copies whose models have different data layouts (the arm's payload body under ``mismatch``)
    step in one physics batch per layout; measurement, law and records still take every copy
    at once. Histories are kept copies first, ``(copies, samples, ...)``: a copy's
    :class:`~flatloops.runner.sim.Run` holds views of its rows (no copy of 64 runs at the end).
    ``whole_data``: keep a whole ``MjData`` per copy (:data:`PERSISTENT`), for a caller that
    draws the plants after :meth:`sync_plants`."""

    def __init__(self, plants: list[MujocoPlant], references: list[Reference], t: np.ndarray, rate: float,
                 n: int, initial_states, noises, delay: int, labels, input_biases, nthread: int = 1,
                 keep_states: bool = False, whole_data: bool = False, actuators=None, velocity_limits=None,
                 sensors=None, estimators=None, seeds=None, observe_readings: bool = False):
        copies = len(plants)
        if not (isinstance(delay, int) and delay >= 0):
            raise InvalidParameter(f"delay must be a whole number of samples >= 0, got {delay!r}")
        self.plants, self.t, self.rate, self.n, self.labels = plants, t, float(rate), n, list(labels)
        self.inputs = m = len(plants[0].actuator_index)  #: the inputs (thrusters may outnumber the axes)
        self.steps = len(t) - 1
        self.copies = copies
        substeps = {p.set_timestep_for(1.0 / rate) for p in plants}
        self.substeps = substeps.pop()
        if len(initial_states) != copies:
            raise InvalidParameter(f"{len(initial_states)} initial states for {copies} copies")
        n_state = self._n_state = len(initial_states[0][0])
        self._flat = slice(0, n)
        size = self.steps + 1
        # the references, one stack per distinct object: (size, distinct, n) per field
        ordered = list({id(r): r for r in references}.values())  # first appearance order
        distinct = {id(r): i for i, r in enumerate(ordered)}
        self._sample = type(references[0])
        self._ref_fields = [np.stack([r[f] for r in ordered], axis=1) for f in range(len(references[0]))]
        self._ref_of = np.array([distinct[id(r)] for r in references])
        self._ref_in_order = bool(np.array_equal(self._ref_of, np.arange(copies)))
        for ref in references:
            if len(ref.p) != len(t):
                raise InvalidParameter(f"reference has {len(ref.p)} samples, the run needs {len(t)}")
        # noise of the noisy copies (the single run's samples, seed for seed), time first
        self._noisy = np.array([z is not None for z in noises])
        self._noise_row = np.cumsum(self._noisy) - 1  # copy -> its column in the noise arrays
        self._noisy_index = _index(np.flatnonzero(self._noisy))
        count = int(self._noisy.sum())
        self._n13 = np.zeros((size, count, n_state)) if count else None
        self._n46 = np.zeros((size, count, n_state)) if count else None
        for i, z in enumerate(noises):
            if z is not None:
                self._n13[:, self._noise_row[i]], self._n46[:, self._noise_row[i]] = z.samples(size, n_state)
        self._delay = delay
        self._pending = [np.zeros((copies, m)) for _ in range(delay)]
        self.bias = np.zeros((copies, m))
        self._biased = np.zeros(copies, bool)
        for i, b in enumerate(input_biases):
            if b is not None:
                b = np.array(b, float)
                if b.shape != (m,):
                    raise InvalidParameter(f"input bias must have {m} entries, got {b.shape}")
                self.bias[i], self._biased[i] = b, True
        self._biased_any = bool(self._biased.any())
        # the actuators and velocity limits, one model for every copy (as in a single run)
        self._stage = None if actuators is None else actuators.stage(copies, m, 1.0 / rate)
        self._velocity_limits = None if velocity_limits is None else np.array(velocity_limits, float)
        # the sensors and the estimators (a columns batch over every copy, ended ones included)
        self._sensors, self._estimate, self._sensing = sensors, None, None
        self.arrivals = None  #: every copy's readings of the instant last observed (observe_readings)
        if sensors is not None and not (observe_readings and estimators is None):
            self.est_e13, self.est_e46 = (np.zeros((copies, self.steps + 1, n_state)) for _ in range(2))
        elif sensors is not None:
            self._sensors = None  # the readings go to whoever observes; no estimate to measure
        if sensors is not None and (estimators is not None or observe_readings):
            from flatloops.sensing.stage import SensingStage

            self._sensing = SensingStage(sensors, self.steps, 1.0 / rate, seeds or [0] * copies)
        if sensors is not None and estimators is not None:
            self._estimate = type(estimators[0]).batch(estimators)
            self._commanded = np.zeros((copies, m))
        # histories, copies first (each copy's rows contiguous: its Run holds views of them)
        self.e13, self.e46 = (np.full((copies, size, n), np.nan) for _ in range(2))
        self.u = np.full((copies, size, m), np.nan)
        self.lyapunov = np.full((copies, size), np.nan)
        self.keep_states = keep_states
        if keep_states:
            self.x13, self.x46 = (np.full((copies, size, n_state), np.nan) for _ in range(2))
            self.x46_star, self.x46_star_dot = (np.full((copies, size, n), np.nan) for _ in range(2))
            self.estimates: list[dict] = [{} for _ in range(copies)]
        self.samples = np.zeros(copies, int)  #: samples recorded per copy
        self.compute = ComputeLog(size, copies)  #: the step times (:mod:`flatloops.util.compute_time`)
        self.status = ["ok"] * copies
        self.failures: list[RunFailure | None] = [None] * copies
        self.active = np.arange(copies)  #: the copies still running
        self.k = 0
        # the physics: one batch per data layout, over the plants' own models
        by_layout: dict[tuple, list[int]] = {}
        for i, plant in enumerate(plants):
            by_layout.setdefault(layout(plant.model), []).append(i)
        self._parts = [_Physics([plants[i] for i in rows], np.array(rows), [initial_states[i] for i in rows],
                                nthread, whole_data or PERSISTENT) for rows in by_layout.values()]
        if len(self._parts) == 1:
            self._qpos, self._qvel = self._parts[0].qpos, self._parts[0].qvel
        else:  # every copy's state gathered here at each instant
            self._qpos = np.empty((copies, plants[0].model.nq))
            self._qvel = np.empty((copies, plants[0].model.nv))
        self._plan = None  # the parts' share of the active copies (_stepping)
        self._disturbed_plan = None  # the disturbed groups' active copies (_disturbed_active)
        act = plants[0].actuator_index
        self._act = None if np.array_equal(act, np.arange(plants[0].model.nu)) else act
        # the disturbed copies, grouped where their plants hold the same force at every instant
        groups: dict[tuple, list[int]] = {}
        for i, p in enumerate(plants):
            if p.applied_force(0.0) is not None:
                groups.setdefault((p.force_source(), tuple(p.disturbed_dofs)), []).append(i)
        self._part_of = np.empty(copies, int)  # copy -> its part, and its row there
        self._local = np.empty(copies, int)
        for j, part in enumerate(self._parts):
            self._part_of[part.rows], self._local[part.rows] = j, np.arange(len(part.rows))
        # per group: its copies, its dofs, and where its force goes while every copy runs
        self._disturbed = [(np.array(rows), np.array(dofs), self._targets(np.array(rows), np.array(dofs)))
                           for (_, dofs), rows in groups.items()]
        self._measure = plants[0].measure_rows
        self._true = None
        self._kernel = episode_kernel(self)  # the bookkeeping in C (None: the NumPy form)

    # -- one control instant -------------------------------------------------------------
    def observe(self):
        """``(t, x13, x46, ref)`` of the active copies (rows), as measured."""
        k, act = self.k, self._rows()
        qpos, qvel = self._qpos, self._qvel
        if len(self._parts) > 1:
            if self._kernel is not None:
                qpos, qvel = self._kernel.gather()
            else:
                for part in self._parts:
                    qpos[part.index], qvel[part.index] = part.qpos, part.qvel
        if self._sensing is not None:  # every copy's truth: the sensors read them all
            every13, every46 = self._measure(qpos, qvel)
            x13, x46 = every13[act], every46[act]
        else:
            x13, x46 = self._measure(qpos[act], qvel[act])
        self._true = (x13, x46)
        rows = self._ref_rows(act)
        # take: a gather along one axis, half the time of indexing with the array here
        ref = self._sample(*[f[k] if rows is None else f[k].take(rows, axis=0) for f in self._ref_fields])
        self._p = ref[0]
        if self._n13 is not None:
            if isinstance(act, slice):  # every copy runs: the noisy ones are a fixed index
                x13, x46 = x13.copy(), x46.copy()
                x13[self._noisy_index] += self._n13[k]
                x46[self._noisy_index] += self._n46[k]
            else:
                noisy = self._noisy[act]
                if noisy.any():
                    x13, x46 = x13.copy(), x46.copy()
                    rows = self._noise_row[self.active[noisy]]
                    x13[noisy] += self._n13[k, rows]
                    x46[noisy] += self._n46[k, rows]
        self._seen = x46
        if self._sensing is not None:
            arrivals = self.arrivals = self._sensing.read(k, every13, every46)
        if self._estimate is not None:
            try:
                x13_hat, x46_hat, _ = self._estimate.rows(self.t[k], arrivals, self._commanded)
            except Exception as exc:  # the copies run alone, each run telling its own failure
                raise ControllerFailure(self.t[k], [], f"the estimators' batch raised {type(exc).__name__}: "
                                        f"{exc}") from exc
            self.est_e13[:, k], self.est_e46[:, k] = x13_hat - every13, x46_hat - every46
            x13, x46 = x13_hat[act], x46_hat[act]
        return self.t[k], x13, x46, ref

    def plain(self) -> bool:
        """Whether every instant can take the plain path of :func:`simulate_batch`: the C bookkeeping, one
        physics batch, no noise, delay, input bias, disturbance or kept states, three
        reference fields (a two-stage chain)."""
        return (self._kernel is not None and len(self._parts) == 1 and self._n13 is None and not self._delay
                and not self._biased_any and not self._disturbed and not self.keep_states
                and len(self._ref_fields) == 3 and self._machine_free())

    def _machine_free(self) -> bool:
        """No actuator stage, velocity limit or sensors (the C bookkeeping has none)."""
        return self._stage is None and self._velocity_limits is None and self._sensing is None

    def _rows(self):
        """The active copies as an index: a slice while every copy runs (cheaper), else an array."""
        return slice(None) if len(self.active) == self.copies else self.active

    def _ref_rows(self, act):
        """Which stacked reference each active copy follows (None: one each, in order)."""
        if isinstance(act, slice) and self._ref_in_order:
            return None
        return self._ref_of[act]

    def apply(self, out: ControlOutput, ended: dict[int, RunFailure] | None = None,
              no_lyapunov: frozenset = frozenset()) -> bool:
        """Record the stacked outputs of the active copies (``out``: one row per active copy;
        ``ended``: positions among them whose controller failed at this instant, which record
        nothing, as in a single run; ``no_lyapunov``: positions that gave no V), hold their
        inputs for one period and step the physics. False once no copy is left."""
        k, act = self.k, self.active
        ended = ended or {}
        if (self._kernel is not None and not ended and not no_lyapunov and not self._delay
                and len(act) == self.copies and self._machine_free() and self._apply_kernel(k, out)):
            return bool(len(self.active))
        if ended:
            rec = np.delete(act, sorted(ended))
            ok = np.setdiff1d(np.arange(len(act)), sorted(ended))
        else:
            rec, ok = self._rows(), slice(None)
        recorded = act if isinstance(rec, slice) else rec  # as copy numbers
        u, x13, x46 = out.u[ok], self._true[0][ok], self._true[1][ok]
        star, v = out.x46_star, out.lyapunov
        flat = self._flat
        self.u[rec, k] = u
        if self._estimate is not None:
            self._commanded[rec] = u
        self.e13[rec, k] = x13[:, flat] - self._p[ok]
        if star is not None:
            self.e46[rec, k] = self._seen[ok][:, flat] - star[ok]
        if v is not None:
            v = v[ok]
            self.lyapunov[rec, k] = v
        if self.keep_states:
            self._keep(k, recorded, ok, out, x13, x46)
        self.samples[rec] = k + 1
        self.k = k + 1
        if ended:
            self._end(dict(ended), act)
        skip = set()
        if no_lyapunov:  # their positions among the recorded copies
            positions = {int(i): j for j, i in enumerate(recorded)}
            skip = {positions[int(act[j])] for j in no_lyapunov if j not in ended}
        lost = {}
        for j in self._runaway(u, v, skip):
            vj = None if v is None or j in skip else float(v[j])
            lost[j] = Divergence(self.t[k], np.concatenate([x13[j], x46[j]]), _why(vj, u[j]))
        if lost:
            self._end(lost, recorded)
        if lost or ended:
            keep = np.isin(recorded, self.active)
            u, x13, x46 = u[keep], x13[keep], x46[keep]
        limits = self._velocity_limits
        if limits is not None and len(self.active):  # rows: the active copies now
            beyond = np.flatnonzero((np.abs(x46[:, :len(limits)]) > limits).any(axis=1))  # one test for all
            stops = {int(j): limit_stop(self.t[k], x13[j], x46[j], limits) for j in beyond}
            if stops:
                before = self.active
                self._end(stops)
                keep = np.isin(before, self.active)
                u, x13, x46 = u[keep], x13[keep], x46[keep]
        if not len(self.active):
            return False
        if k == self.steps:
            self.active = self.active[:0]
            return False
        act = self._rows()
        if self._delay:
            held = self._pending.pop(0)
            fresh = np.zeros((self.copies, self.inputs))
            fresh[act] = u
            self._pending.append(fresh)
            u = held[act]
        if self._stage is not None:
            u = self._stage(u, act)
        if self._biased_any:
            u = u + self.bias[act]
        self._step(u, x13, x46)
        return bool(len(self.active))

    def _apply_kernel(self, k: int, out: ControlOutput) -> bool:
        """:meth:`apply` while every copy runs, its records, bound and inputs in C
        (:mod:`flatloops.runner.episode_kernel`); False where a bound fails (nothing but the
        records was done: :meth:`apply`'s NumPy form then decides, writing the same records)."""
        hold = k != self.steps
        x13, x46 = self._true
        if not self._kernel.record(k, out.u, out.x46_star, out.lyapunov, x13, self._seen, self._p, hold,
                                   _SAFE_U, _SAFE_V):
            return False
        if self.keep_states:
            self._keep(k, self.active, slice(None), out, x13, x46)
        self.k = k + 1
        if not hold:
            self.active = self.active[:0]
            return True
        self._disturb(True)
        for part, _, _ in self._stepping():
            part.batch.step(ids=None, nstep=self.substeps)
        if self._kernel.resets():
            before = self._kernel.before
            lost = {}
            for part, mine, _ in self._stepping():
                lost.update(self._reset_in(part, mine, part.time <= before[part.rows], x13, x46))
            self._end(lost)
        return True

    def _stepping(self):
        """Per part: its active copies as positions in ``self.active`` and as its own rows
        (None where every copy of the part runs), recomputed when copies end."""
        if self._plan is None or self._plan[0] is not self.active:
            shares = []
            for j, part in enumerate(self._parts):
                mine = np.flatnonzero(self._part_of[self.active] == j)
                if len(mine):
                    local = self._local[self.active[mine]]
                    shares.append((part, mine, None if len(mine) == len(part.rows) else local))
            self._plan = (self.active, shares)
        return self._plan[1]

    def _targets(self, rows: np.ndarray, dofs: np.ndarray) -> list:
        """Where a force on ``dofs`` of copies ``rows`` goes: (part, index of its qfrc_applied)."""
        out = []
        for j, part in enumerate(self._parts):
            mine = rows[self._part_of[rows] == j]
            if len(mine):
                out.append((part, np.ix_(self._local[mine], dofs)))
        return out

    def _disturbed_active(self) -> list:
        """``self._disturbed`` for the active copies only (groups with none left dropped),
        recomputed when copies end, as :meth:`_stepping` is."""
        if self._disturbed_plan is None or self._disturbed_plan[0] is not self.active:
            groups = []
            for rows, dofs, _ in self._disturbed:
                rows = rows[np.isin(rows, self.active)]
                if len(rows):
                    groups.append((rows, dofs, self._targets(rows, dofs)))
            self._disturbed_plan = (self.active, groups)
        return self._disturbed_plan[1]

    def _step(self, u: np.ndarray, x13: np.ndarray, x46: np.ndarray) -> None:
        """Hold ``u`` (a row per active copy) on the actuators, hold the disturbances, and step
        every part's physics one control period; end the copies MuJoCo reset."""
        whole = len(self.active) == self.copies
        for part, mine, local in self._stepping():
            mine_u = u if len(self._parts) == 1 else u[part.index if whole else mine]
            rows = slice(None) if local is None else local
            if self._act is None:
                part.ctrl[rows] = mine_u
            elif local is None:
                part.ctrl[:, self._act] = mine_u
            else:
                part.ctrl[np.ix_(local, self._act)] = mine_u
        self._disturb(whole)
        lost = {}
        for part, mine, local in self._stepping():
            before = part.time.copy() if local is None else part.time[local]
            part.batch.step(ids=None if local is None else local, nstep=self.substeps)
            reset = (part.time if local is None else part.time[local]) <= before
            if reset.any():
                lost.update(self._reset_in(part, mine, reset, x13, x46))
        if lost:
            self._end(lost)

    def _disturb(self, whole: bool) -> None:
        """Hold each disturbed group's force for the next step (``whole``: every copy runs)."""
        for rows, _, targets in self._disturbed if whole else self._disturbed_active():
            first = int(rows[0])
            now = self._parts[self._part_of[first]].time[self._local[first]]
            force = self.plants[first].applied_force(now)  # one force for the group, held on each copy
            for part, index in targets:
                part.qfrc[index] = force

    def _reset_in(self, part: _Physics, mine, reset: np.ndarray, x13, x46) -> dict[int, RunFailure]:
        """The failures of the copies of ``part`` that MuJoCo reset (``reset``: per row of
        ``mine``, their positions among the active copies), by position."""
        lost = {}
        for j in np.flatnonzero(reset):
            position = int(mine[j])
            i = int(self.active[position])
            plant = self.plants[i]
            part.batch.get_data(int(self._local[i]), plant.data)
            reason = plant.bad_physics() or "MuJoCo reset the simulation (unstable physics)"
            state = np.concatenate([x13[position], x46[position]])
            lost[position] = Divergence(self.t[self.k], state, f"{reason} in the control step that "
                                        f"began at t = {self.t[self.k - 1]:.4f} s")
        return lost

    def _keep(self, k, rec, ok, out, x13, x46) -> None:
        """The states, setpoints and estimates at instant k (``keep_states``)."""
        self.x13[rec, k], self.x46[rec, k] = x13, x46
        if out.x46_star is not None:
            self.x46_star[rec, k] = out.x46_star[ok]
        if out.x46_star_dot is not None:
            self.x46_star_dot[rec, k] = out.x46_star_dot[ok]
        if out.estimates is not None:
            for name, value in out.estimates.items():
                value = np.asarray(value, float)[ok]
                for j, i in enumerate(rec):
                    store = self.estimates[i].get(name)
                    if store is None:
                        store = self.estimates[i][name] = np.full((self.steps + 1, *value.shape[1:]), np.nan)
                    store[k] = value[j]

    def _runaway(self, u: np.ndarray, v, skip) -> list[int]:
        """Rows of the copies whose V + |u|^2 is not below RUNAWAY (the Episode's check, V = 0
        for the rows in ``skip``, which gave none; the exact sum only where cheap bounds do not
        settle it)."""
        if not u.size:
            return []  # no copy recorded an input at this instant
        if np.abs(u).max() < _SAFE_U and (v is None or (not skip and v.max() < _SAFE_V)):
            return []  # every copy far below (NaN fails both tests)
        big = ~(np.abs(u).max(axis=1) < _SAFE_U)
        if v is not None:
            if skip:
                v = v.copy()
                v[list(skip)] = 0.0
            big |= ~(v < _SAFE_V)
        if not big.any():
            return []
        out = []
        for j in np.nonzero(big)[0]:
            vj = 0.0 if v is None or j in skip else float(v[j])
            if not (vj + float(u[j] @ u[j]) < RUNAWAY):
                out.append(int(j))
        return out

    def _end(self, lost: dict[int, RunFailure], among=None) -> None:
        """End the copies at positions ``lost`` among ``among`` (default: the active copies)."""
        among = self.active if among is None else among
        gone = {int(among[j]) for j in lost}
        for j, failure in lost.items():
            i = int(among[j])
            self.failures[i] = failure
            self.status[i] = status_of(failure)
        self.active = np.array([i for i in self.active if int(i) not in gone], int)

    # -- results ---------------------------------------------------------------------------
    def run(self, i: int) -> Run:
        """Copy i's :class:`~flatloops.runner.sim.Run` (without the states unless ``keep_states``)."""
        s = slice(0, int(self.samples[i]))
        ref = self._ref_fields
        r = self._ref_of[i]
        empty = np.zeros((0, self.n))
        kept = self.keep_states
        plant = self.plants[i]
        return Run(
            t=self.t[s], x13=self.x13[i, s] if kept else empty, x46=self.x46[i, s] if kept else empty,
            x13_ref=ref[0][s, r], x13_ref_dot=ref[1][s, r],
            x46_star=self.x46_star[i, s] if kept else empty,
            x46_star_dot=self.x46_star_dot[i, s] if kept else empty, u=self.u[i, s], e13=self.e13[i, s],
            e46=self.e46[i, s], lyapunov=self.lyapunov[i, s], rate=self.rate,
            substeps=self.substeps, physics_dt=plant.timestep, integrator=plant.integrator,
            status=self.status[i], failure=self.failures[i],
            estimates={name: v[s] for name, v in self.estimates[i].items()} if kept else {},
            u_limits=plant.input_limits(), input_bias=self.bias[i].copy() if self._biased[i] else None,
            compute=self.compute.of(i, int(self.samples[i])),
            est_e13=None if self._sensors is None else self.est_e13[i, s],
            est_e46=None if self._sensors is None else self.est_e46[i, s],
        )

    def sync_plants(self) -> None:
        """Give every copy's final state to its plant's ``MjData`` (with ``whole_data`` the
        whole data, derived fields as a single run leaves them; else the state): now where the
        plant has its data, else when the plant first makes it
        (:meth:`~flatloops.plants.base.MujocoPlant.hold_state_elsewhere`)."""
        for i, plant in enumerate(self.plants):
            batch = self._parts[self._part_of[i]].batch
            plant.hold_state_elsewhere(partial(batch.get_data, int(self._local[i])))


def simulate_batch(plants: list[MujocoPlant], controllers: list, references: list[Reference], t: np.ndarray,
                   rate: float, initial_states, noises: list[Noise | None] | None = None, delay: int = 0,
                   labels=None, input_biases=None, nthread: int = 1, keep_states: bool = False,
                   counts: dict | None = None, actuators=None, velocity_limits=None, sensors=None,
                   estimators=None, seeds=None) -> list[Run]:
    """Run ``controllers[i]`` on ``plants[i]`` along ``references[i]`` (sampled at ``t``) for
    every copy i at once; the :class:`~flatloops.runner.sim.Run` of each, bitwise equal to
    :func:`~flatloops.runner.sim.simulate`'s (module docstring). All controllers are of one class.
    ``counts``, if given, gets how many instants the law ran ``vectorised`` and ``alone``
    (copy by copy). ``actuators``, ``velocity_limits``, ``sensors``: the machine's, one for every
    copy (as for :class:`~flatloops.runner.sim.Episode`); ``estimators``: each copy's (of one
    class, batched by its :meth:`~flatloops.estimators.Estimator.batch`), or None (truth);
    ``seeds``: each copy's seed of the readings."""
    with noting_interrupts():  # the user's Ctrl-C, told from a controller's own raise
        return _simulate_batch(plants, controllers, references, t, rate, initial_states, noises, delay,
                               labels, input_biases, nthread, keep_states, counts, actuators, velocity_limits,
                               sensors, estimators, seeds)


def _simulate_batch(plants, controllers, references, t, rate, initial_states, noises, delay, labels,
                    input_biases, nthread, keep_states, counts, actuators=None,
                    velocity_limits=None, sensors=None, estimators=None, seeds=None) -> list[Run]:
    copies = len(plants)
    noises = noises or [None] * copies
    labels = labels or [getattr(c, "name", "") or type(c).__name__ for c in controllers]
    input_biases = input_biases or [None] * copies
    n = len(references[0].p[0])
    episode = BatchEpisode(plants, references, t, rate, n, initial_states, noises, delay, labels,
                           input_biases, nthread, keep_states, actuators=actuators,
                           velocity_limits=velocity_limits, sensors=sensors, estimators=estimators,
                           seeds=seeds)
    law = _vectorised(controllers, episode.active, keep_states)
    log = episode.compute
    ticket = WATCH.current  # the batch's limits (flatloops.runner.watch)
    try:
        rows_step = getattr(law, "rows_step", None) if episode.plain() else None
        rows_step = None if rows_step is None else rows_step()
        going = True
        if rows_step is not None:
            going = _run_plain(episode, rows_step, counts)
            if going and len(episode.active) != copies:  # copies ended: the rest, as below
                _sync(law)
                law = _vectorised(controllers, episode.active, keep_states)
        while going:
            active = episode.active
            _check_time(ticket, episode)
            t_k, x13, x46, ref = episode.observe()
            ended: dict[int, RunFailure] = {}
            no_v: frozenset = frozenset()
            out = vector_error = None
            if law is not None:
                k = episode.k
                w0 = time.perf_counter()
                c0 = time.thread_time()
                try:
                    out = law.step(t_k, x13, x46, ref)
                except BaseException as exc:
                    if users_interrupt(exc):
                        raise
                    out, vector_error = None, exc  # find the copy that raised, one by one
                    _sync(law)
                else:  # one call for every active copy: each is given its share
                    c1 = time.thread_time()
                    w1 = time.perf_counter()
                    log.share(k, active, (w1 - w0) / len(active), (c1 - c0) / len(active))
            stepped_alone = out is None
            if counts is not None:
                key = "alone" if stepped_alone else "vectorised"
                counts[key] = counts.get(key, 0) + 1
            if stepped_alone:
                out, ended, no_v = _one_by_one(episode, controllers, active, t_k, x13, x46, ref)
                if vector_error is not None and not ended:  # every copy stepped alone: a bug
                    debug.show(vector_error, "the columns step raised")
                    raise _columns_bug(controllers[0], vector_error, t_k)
            if not episode.apply(out, ended, no_v):
                break
            if law is not None and stepped_alone:  # the copies' own objects moved on
                law = _vectorised(controllers, episode.active, keep_states)
            elif law is not None and len(episode.active) != len(active):
                _sync(law)
                law = _vectorised(controllers, episode.active, keep_states)
    except KeyboardInterrupt:
        for i in episode.active:
            episode.status[int(i)] = "interrupted"
    if law is not None:
        _sync(law)
    episode.sync_plants()
    return [episode.run(i) for i in range(copies)]


def _run_plain(episode: BatchEpisode, rows_step, counts: dict | None) -> bool:
    """The instants of ``episode`` while every copy runs, through a law's step on rows
    (``rows_step(x13, x46, p, v, a) -> (u, x46*, V)``, bitwise its columns step): the
    measurement, the law and :meth:`BatchEpisode.apply`, without the columns round trip and the
    loop's general cases (the Python of an instant of 64 arm copies, about a seventh less).
    Returns at the first instant it cannot take (the law raised, or copies ended), for
    :func:`simulate_batch`'s loop to go on from there; False when the episode is over."""
    log, fields, copies = episode.compute, episode._ref_fields, episode.copies
    measure, qpos, qvel = episode._measure, episode._qpos, episode._qvel
    rows = None if episode._ref_in_order else episode._ref_of
    wall, cpu = time.perf_counter, time.thread_time
    ticket = WATCH.current
    while True:
        k, active = episode.k, episode.active
        _check_time(ticket, episode)
        x13, x46 = measure(qpos, qvel)
        p, v, a = (f[k] if rows is None else f[k].take(rows, axis=0) for f in fields)
        w0 = wall()
        c0 = cpu()
        try:
            u, star, lyapunov = rows_step(x13, x46, p, v, a)
        except BaseException as exc:
            if users_interrupt(exc):
                raise
            return True  # the loop takes this instant again and finds the copy that raised
        c1 = cpu()
        log.share(k, active, (wall() - w0) / copies, (c1 - c0) / copies)
        if counts is not None:
            counts["vectorised"] = counts.get("vectorised", 0) + 1
        episode._true, episode._seen, episode._p = (x13, x46), x46, p  # what apply reads (observe)
        if not episode.apply(ControlOutput(u, star, None, lyapunov, None)):
            return False
        if len(episode.active) != copies:
            return True


def _check_time(ticket, episode: BatchEpisode) -> None:
    """Note the batch's progress; raise :class:`~flatloops.runner.watch.OverTime` past its
    ticket's deadline, KeyboardInterrupt when asked to stop (:mod:`flatloops.runner.watch`)."""
    now = time.perf_counter()
    t = episode.t[episode.k]
    progress = WATCH.progress
    progress[0], progress[1] = t, now
    if now > ticket.deadline:
        raise OverTime(f"a batch of {episode.copies} runs passed its wall-time limit at t = {t:.4f} s")
    if ticket.stop is not None:
        raise KeyboardInterrupt


def _columns_bug(controller, exc: Exception, t: float) -> ColumnsMismatch:
    """The error of a class whose columns step failed where each copy's own step did not."""
    what = exc if isinstance(exc, ColumnsMismatch) else f"its columns step raised {type(exc).__name__}: {exc}"
    return ColumnsMismatch(f"controller {type(controller).__name__!r} declares columns = True, but at "
                           f"t = {t:.4f} s {what}, while each copy's own step did not; make its step "
                           "elementwise over the copies axis or remove columns = True")


def _vectorised(controllers, active, estimates: bool):
    """The vectorised batch of the active copies' controllers, or None (called one by one);
    ``estimates``: whether the episode keeps them (a batch with ``report_estimates`` is told)."""
    batch = getattr(type(controllers[0]), "batch", None)
    if batch is None:
        return None
    law = batch([controllers[i] for i in active])
    if isinstance(law, LoopedBatch):
        return None
    if hasattr(law, "report_estimates"):
        law.report_estimates = estimates
    return law


def _sync(law) -> None:
    sync = getattr(law, "sync", None)
    if sync is not None:
        sync()


def _one_by_one(episode: BatchEpisode, controllers, active, t_k, x13, x46, ref):
    """Each active copy's own ``step``, as a single run calls it; a copy that raises or returns
    a bad shape is ended (a bad shape at t = 0 is bad input, as in a single run)."""
    m, n, inputs = len(active), episode.n, episode.inputs
    u = np.full((m, inputs), np.nan)
    star, star_dot, lyap = np.full((m, n), np.nan), np.full((m, n), np.nan), np.full(m, np.nan)
    has_star = has_dot = has_v = False
    no_v = set()
    estimates = None
    ended: dict[int, RunFailure] = {}
    sample = type(ref)
    log, k = episode.compute, episode.k
    wall, cpu = time.perf_counter, time.thread_time
    for j, i in enumerate(active):
        label = episode.labels[i]
        try:
            given = sample(*(f[j] for f in ref))
            w0 = wall()
            c0 = cpu()
            o = controllers[i].step(t_k, x13[j], x46[j], given)
            c1 = cpu()
            log.wall[i, k] = wall() - w0
            log.cpu[i, k] = c1 - c0
            o = as_output(o)
        except BaseException as exc:
            if users_interrupt(exc):
                raise
            debug.show(exc, f"controller {label!r} raised at t = {t_k:.4f} s")
            ended[j] = raised(t_k, np.concatenate([episode._true[0][j], episode._true[1][j]]), label, exc)
            continue
        if o.u.shape != (inputs,):
            what = (f"{label!r} returned an input of shape {o.u.shape}; the system has {inputs} inputs, "
                    f"shape ({inputs},)")
            if episode.k == 0:
                raise InvalidParameter(f"controller {what}")
            ended[j] = ControllerFailure(t_k, np.concatenate([episode._true[0][j], episode._true[1][j]]),
                                         what)
            continue
        u[j] = o.u
        if o.x46_star is not None:
            star[j], has_star = o.x46_star, True
        if o.x46_star_dot is not None:
            star_dot[j], has_dot = o.x46_star_dot, True
        if o.lyapunov is not None:
            lyap[j], has_v = o.lyapunov, True
        else:
            no_v.add(j)
        if o.solver is not None:
            log.solved(k, o.solver, i)
        if o.estimates is not None and episode.keep_states:
            estimates = estimates or {}
            for name, value in o.estimates.items():
                value = np.asarray(value, float)
                estimates.setdefault(name, np.full((m, *value.shape), np.nan))[j] = value
    return ControlOutput(u, star if has_star else None, star_dot if has_dot else None,
                         lyap if has_v else None, estimates), ended, frozenset(no_v)
