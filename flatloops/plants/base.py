"""MuJoCo plants: the physics in the loop.

A plant owns an ``MjModel``/``MjData`` pair (the data made on first use), takes a control
input, steps the physics and returns the measured state. Joints and actuators are addressed by
name. The controller never sees this object's MuJoCo internals, only :meth:`MujocoPlant.measure`.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.plants import callbacks


def _keep_warnings_in_memory() -> None:
    """MuJoCo's default warning handler appends to ``MUJOCO_LOG.TXT`` in the working folder
    (on a diverging run, say). flatloops reads MuJoCo's warning counters instead
    (:meth:`MujocoPlant.bad_physics`), so unless the user set a handler of their own, warnings
    only go to :data:`MUJOCO_WARNINGS` (the last few, for diagnosis)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda message: _remember(MUJOCO_WARNINGS, message))


def _remember(log: list[str], message: str, keep: int = 20) -> None:
    log.append(message)
    del log[:-keep]


MUJOCO_WARNINGS: list[str] = []
_keep_warnings_in_memory()

#: Largest physics timestep [s]; the runner shortens it so that it divides the control period.
MAX_PHYSICS_DT = 1e-3


def load_model(path: str | Path) -> mujoco.MjModel:
    """Compile the MJCF file ``path``; safe while a passive callback is installed."""
    with callbacks.suspended():
        return mujoco.MjModel.from_xml_path(str(path))


def constraint_free(model: mujoco.MjModel) -> bool:
    """Whether no constraint of ``model`` can ever become active: no contact (contacts disabled,
    or no geom that collides and no explicit pair), no equality, no flex, no limited joint or
    tendon, no friction loss. MuJoCo's constraint stage then only sets :math:`\\ddot q` to the
    unconstrained :math:`\\ddot q_{smooth}`, so disabling it (``mjDSBL_CONSTRAINT``) leaves
    every step bitwise the same and saves about 15 % of an RK4 step on the arm and the AUV (5 %
    of a batched copy-step; every committed row unchanged). The UR5 and Panda have joint
    limits: theirs stays."""
    colliding = bool(np.any(model.geom_contype != 0) and np.any(model.geom_conaffinity != 0))
    contacts = not (model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT) and (
        model.npair > 0 or colliding)
    limited = bool(np.any(model.jnt_limited)) or bool(model.ntendon and np.any(model.tendon_limited))
    friction = bool(np.any(model.dof_frictionloss)) or bool(
        model.ntendon and np.any(model.tendon_frictionloss))
    return not (contacts or limited or friction or model.neq or model.nflex)


def saved_bytes(model: mujoco.MjModel) -> bytes:
    """``model`` as ``mj_saveModel`` writes it: equal bytes, equal models (every option, array
    and custom field)."""
    blob = np.empty(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, blob)
    return blob.tobytes()


class MujocoPlant:
    """A MuJoCo model whose actuators take the control input directly.

    Args:
        model: the compiled MuJoCo model (its actuator ranges may be changed).
        joints: names of the joints whose positions and velocities make the measured state.
        actuators: names of the actuators, in the order of the control vector.
        ctrl_limits: symmetric actuator limits ``|u_i| <= limit_i`` enforced by MuJoCo's ctrlrange
            (saturation the controller does not know of); None: unlimited.
    """

    def __init__(self, model: mujoco.MjModel, joints: list[str], actuators: list[str],
                 ctrl_limits: np.ndarray | None = None):
        if ctrl_limits is not None:
            limits = np.broadcast_to(np.asarray(ctrl_limits, float), (len(actuators),))
            if not np.all(limits > 0):
                raise InvalidParameter(f"actuator limits must be > 0, got {limits.tolist()}")
            for name, limit in zip(actuators, limits, strict=True):
                i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
                model.actuator_ctrllimited[i] = 1
                model.actuator_ctrlrange[i] = (-limit, limit)
        self.model = model
        if constraint_free(model):  # qacc = qacc_smooth whatever the stage does: skip its cost
            model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        self._data: mujoco.MjData | None = None  # made on first use (data)
        self._data_source: Callable[[mujoco.MjData], None] | None = None
        self.joint_names = list(joints)
        self.actuator_names = list(actuators)
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
        missing = [j for j, i in zip(joints, ids, strict=True) if i < 0]
        if missing:
            raise InvalidParameter(f"joint {missing[0]!r} is not in the model")
        self.qpos_index = np.array([model.jnt_qposadr[i] for i in ids])
        self.dof_index = np.array([model.jnt_dofadr[i] for i in ids])
        act = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in actuators]
        if any(i < 0 for i in act):
            raise InvalidParameter(f"actuator {actuators[act.index(-1)]!r} is not in the model")
        self.actuator_index = np.array(act)
        self._contiguous = bool(
            np.all(np.diff(self.qpos_index) == 1)
            and np.all(np.diff(self.dof_index) == 1)
            and np.all(self.actuator_index == np.arange(len(act)))
            and len(act) == model.nu
        )


    @property
    def data(self) -> mujoco.MjData:
        """The plant's ``MjData``, made on first use (and filled by the batch that stepped the
        plant last, if one did: :meth:`hold_state_elsewhere`). A batch of runs
        (:mod:`flatloops.runner.batch`) steps its copies as rows of state and needs no whole
        data per plant; making one costs about 0.4 ms in MuJoCo's Python, a fifth of what
        starting a sweep's run costs."""
        if self._data is None:
            self._data = mujoco.MjData(self.model)
            source, self._data_source = self._data_source, None
            if source is not None:
                source(self._data)
        return self._data

    @contextlib.contextmanager
    def lent_data(self, data: mujoco.MjData):
        """Inside the block, :attr:`data` is ``data`` (an ``MjData`` of a model with this
        model's layout, as :class:`mujoco.batch.Batch` shares one per thread), e.g. for a
        :meth:`reset` whose state a batch copies; the plant's own data, if any, is untouched."""
        own = self._data
        self._data = data
        try:
            yield data
        finally:
            self._data = own

    def hold_state_elsewhere(self, fill: Callable[[mujoco.MjData], None]) -> None:
        """The plant's state is held elsewhere (a batch's row): its own data, if it has one, is
        filled now with ``fill(data)``; else :attr:`data` calls ``fill`` when it is first made."""
        if self._data is not None:
            fill(self._data)
        else:
            self._data_source = fill

    def input_limits(self) -> np.ndarray:
        """The actuators' limits :math:`|u_i| \\le` limit_i as MuJoCo enforces them (ctrlrange),
        inf where an actuator is unlimited, in the order of the control vector."""
        i = self.actuator_index
        limited = self.model.actuator_ctrllimited[i].astype(bool)
        return np.where(limited, np.abs(self.model.actuator_ctrlrange[i]).min(axis=1), np.inf)

    @property
    def timestep(self) -> float:
        """Physics timestep [s]."""
        return float(self.model.opt.timestep)

    @property
    def integrator(self) -> str:
        return mujoco.mjtIntegrator(self.model.opt.integrator).name.removeprefix("mjINT_")

    #: the largest physics step a run may take [s] (the system's, chosen by measured
    #: convergence: :attr:`flatloops.systems.System.physics_dt`; ``--physics-dt`` refines it)
    max_physics_dt: float = MAX_PHYSICS_DT

    def set_timestep_for(self, control_period: float) -> int:
        """Choose the largest physics step <= :attr:`max_physics_dt` that divides
        ``control_period`` [s]; return the number of physics steps per control step."""
        substeps = max(1, math.ceil(control_period / self.max_physics_dt - 1e-9))
        self.model.opt.timestep = control_period / substeps
        return substeps

    def reset(self, x13: np.ndarray, x46: np.ndarray) -> None:
        """Put the plant at configuration ``x13`` and velocity ``x46``, at rest otherwise."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qpos_index] = x13
        self.data.qvel[self.dof_index] = x46
        mujoco.mj_forward(self.model, self.data)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """The measured state ``(x13, x46)`` (copies)."""
        if self._contiguous:
            i, j = self.qpos_index[0], self.dof_index[0]
            n = len(self.qpos_index)
            return self.data.qpos[i : i + n].copy(), self.data.qvel[j : j + n].copy()
        return self.data.qpos[self.qpos_index], self.data.qvel[self.dof_index]

    def measure_rows(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The measured states of many copies of this plant from their ``qpos`` and ``qvel``
        (one row per copy, as :class:`mujoco.batch.Batch` binds them): ``(x13, x46)``, one row
        per copy, row i bitwise equal to :meth:`measure` of copy i (fresh arrays)."""
        return qpos[:, self.qpos_index], qvel[:, self.dof_index]

    def applied_force(self, time: float) -> np.ndarray | None:
        """The external generalized force [N m or N] this plant holds on ``qfrc_applied`` over
        the control step that begins at ``time`` [s] (on :attr:`disturbed_dofs`), or None."""
        return None

    #: the dofs :meth:`applied_force` acts on
    disturbed_dofs: np.ndarray | None = None

    def force_source(self) -> object:
        """What :meth:`applied_force` depends on besides the time: plants that return equal
        sources (and act on the same dofs) hold the same force at every instant, so that a batch
        computes it once for all of them. Default: the plant itself (its force is its own)."""
        return self

    def actuate(self, u: np.ndarray) -> None:
        """Hold ``u`` on the actuators until the next call (zero-order hold)."""
        if self._contiguous:
            self.data.ctrl[:] = u
        else:
            self.data.ctrl[self.actuator_index] = u

    def step(self, substeps: int = 1) -> bool:
        """Advance the physics by ``substeps`` timesteps. False when MuJoCo found the physics
        unstable and reset the state (it does so silently, with a warning counter)."""
        before = self.data.time
        mujoco.mj_step(self.model, self.data, substeps)
        return self.data.time > before

    def bad_physics(self) -> str | None:
        """A reason when MuJoCo flagged unstable physics (it then resets the state silently)."""
        for warning in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                        mujoco.mjtWarning.mjWARN_BADQPOS):
            if self.data.warning[warning].number > 0:
                return f"MuJoCo reported {warning.name.removeprefix('mjWARN_')} (unstable physics)"
        return None

    def without_callbacks(self) -> MujocoPlant:
        """A plant of the same model with no Python callbacks: the bare MuJoCo cost (for
        benchmarks). Itself when it has none."""
        return self

    def close(self) -> None:
        """Release what the plant holds in the process (callbacks, in subclasses)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
