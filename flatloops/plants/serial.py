"""Fully actuated serial manipulators in MuJoCo, optionally perturbed.

One class serves the planar arm (MJCF asset) and the example-robot-data robots (URDF): a
:class:`SerialArmSpec` says how to get the model's ``MjSpec`` and which joints, actuators and
tool point it has. Perturbations, for the benchmark scenarios (the controller's model never sees
them), are programmatic edits of the ``MjSpec``:

- ``payload_mass`` [kg]: a solid sphere of radius 30 mm fixed at the tool point;
- ``inertia_scale``: factors on the inertia tensors of the links moved by each joint;
- ``ctrl_limits`` [N m]: torque saturation through MuJoCo's ``ctrlrange``;
- ``disturbance``: external joint torque [N m] as a function of time [s], applied through
  ``qfrc_applied`` and held over each control step;
- ``friction``: joint friction (:mod:`flatloops.plants.friction`), on the link joints (the
  elastic arm's: on its rotors).
"""

from __future__ import annotations

import copy
import functools
import threading
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from flatloops.parameters.friction import JointFriction, SigmoidFriction
from flatloops.plants import callbacks
from flatloops.plants import friction as joint_friction
from flatloops.plants.base import MAX_PHYSICS_DT, MujocoPlant, saved_bytes

#: the radius of the payload's solid sphere [m]
PAYLOAD_RADIUS = 0.03


@dataclass(frozen=True)
class SerialArmSpec:
    """How to build a serial manipulator's MuJoCo model.

    Attributes:
        load: returns a fresh ``MjSpec`` of the unperturbed robot.
        joints: the actuated joints, base to tool.
        tool: the tool point in the frame of the last joint's body [m].
        effort: torque limits [N m] to give the motors when the model has none (URDF), or None
            when the model defines its actuators (MJCF).
    """

    load: Callable[[], mujoco.MjSpec]
    joints: tuple[str, ...]
    tool: tuple[float, float, float]
    effort: tuple[float, ...] | None = None

    def fresh(self) -> mujoco.MjSpec:
        """A copy of the ``MjSpec`` that ``load`` gave on first use (parsing took 0.17 ms a
        plant, a copy 0.01 ms; the two compile to the same model byte for byte, tested)."""
        return _loaded(self).copy()


@functools.lru_cache(maxsize=16)
def _loaded(spec: SerialArmSpec) -> mujoco.MjSpec:
    return spec.load()


def build_model(spec: SerialArmSpec, payload_mass: float = 0.0, inertia_scale=None,
                friction_field: bool = False) -> mujoco.MjModel:
    """``spec`` with motors (named after the joints), a payload at the tool point and scaled
    link inertias; physics RK4 at 1 ms as for every plant.

    With a payload, where the spec allows it (``_payload_template``), the model is a copy
    of one compiled with a payload, its payload's mass and inertia set and MuJoCo's derived
    constants recomputed (:func:`with_payload`): the bytes of compiling it (tested over masses
    and scales) in half the time, for a sweep whose every run has a payload of its own (the
    compiler took 0.41 ms a run, a copy 0.18 ms). ``friction_field``: with the numeric field of
    the sigmoid friction's C callback (:func:`flatloops.plants.friction.add_field`)."""
    if friction_field:
        return compile_model(spec, payload_mass, inertia_scale, friction_field=True)
    if payload_mass > 0:
        scale = None if inertia_scale is None else tuple(float(f) for f in np.ravel(inertia_scale))
        template = _payload_template(spec, scale)
        if template is not None:
            return with_payload(template, payload_mass)
    return compile_model(spec, payload_mass, inertia_scale)


@dataclass(frozen=True)
class _PayloadTemplate:
    """A compiled model with a payload, the scratch data its copies' constants are computed in
    (one per template, used under ``lock``) and the payload's body id."""

    model: mujoco.MjModel
    data: mujoco.MjData
    body: int
    lock: threading.Lock


#: the payload masses [kg] a template is compiled with and checked at
TEMPLATE_MASSES = (1.0, 0.37)


@functools.lru_cache(maxsize=16)
def _payload_template(spec: SerialArmSpec, inertia_scale: tuple | None) -> _PayloadTemplate | None:
    """The template of ``spec``'s models with a payload, or None where a copy does not give the
    compiler's bytes (the UR5 and the Panda: MuJoCo fuses their URDF's static payload body into
    the last link, whose inertia then depends on it; they compile every time). Checked once per
    template, at a second mass."""
    scale = None if inertia_scale is None else np.array(inertia_scale)
    model = compile_model(spec, TEMPLATE_MASSES[0], scale)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "payload")
    template = _PayloadTemplate(model, mujoco.MjData(model), body, threading.Lock())
    probe = TEMPLATE_MASSES[1]
    return template if saved_bytes(with_payload(template, probe)) == saved_bytes(
        compile_model(spec, probe, scale)) else None


def with_payload(template: _PayloadTemplate, payload_mass: float) -> mujoco.MjModel:
    """A copy of ``template``'s model with a payload of ``payload_mass`` [kg] (the mass and
    the inertia of a solid sphere of :data:`PAYLOAD_RADIUS`) and the derived constants as the
    compiler computes them: ``mj_setConst`` (subtree masses, inverse weights, ``dof_M0``,
    actuator constants) and the statistics that depend on the masses, ``stat.meanmass`` (the
    bodies' mean mass) and ``stat.meaninertia`` (the mean diagonal of M at ``qpos0``), summed
    in the compiler's order."""
    model = copy.copy(template.model)
    model.body_mass[template.body] = payload_mass
    model.body_inertia[template.body] = _payload_inertia(payload_mass)
    with template.lock:
        data = template.data
        mujoco.mj_setConst(model, data)  # leaves M at qpos0 in data
        diagonal = data.M[model.M_rowadr + model.M_rownnz - 1].tolist()
    mean_mass = 0.0
    for mass in model.body_mass[1:].tolist():
        mean_mass += mass
    model.stat.meanmass = mean_mass / (model.nbody - 1)
    mean_inertia = 0.0
    for value in diagonal:
        mean_inertia += value
    model.stat.meaninertia = mean_inertia / model.nv
    return model


def _payload_inertia(payload_mass: float) -> list[float]:
    """The principal inertia [kg m^2] of a solid sphere of ``payload_mass`` and radius
    :data:`PAYLOAD_RADIUS`."""
    return [0.4 * payload_mass * PAYLOAD_RADIUS**2] * 3


def compile_model(spec: SerialArmSpec, payload_mass: float = 0.0, inertia_scale=None,
                  friction_field: bool = False) -> mujoco.MjModel:
    """:func:`build_model` by MuJoCo's compiler (the reference of :func:`with_payload`)."""
    s = spec.fresh()
    if friction_field:
        joint_friction.add_field(s)
    s.option.integrator = mujoco.mjtIntegrator.mjINT_RK4  # URDF files get Euler by default
    s.option.timestep = MAX_PHYSICS_DT
    if spec.effort is not None:
        for joint, effort in zip(spec.joints, spec.effort, strict=True):
            motor = s.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            motor.gainprm[0] = 1.0
            motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            motor.ctrlrange = [-effort, effort]
    links = [s.joint(j).parent for j in spec.joints]
    if inertia_scale is not None:
        for body, scale in zip(links, inertia_scale, strict=True):
            body.inertia = np.asarray(body.inertia) * scale
            if np.any(body.fullinertia):
                body.fullinertia = np.asarray(body.fullinertia) * scale
    if payload_mass > 0:
        payload = links[-1].add_body(name="payload", pos=spec.tool)
        payload.explicitinertial = True
        payload.ipos = [0.0, 0.0, 0.0]  # MjSpec would otherwise copy the body's pos here
        payload.mass = payload_mass
        payload.inertia = _payload_inertia(payload_mass)
        payload.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PAYLOAD_RADIUS, 0, 0],
                         contype=0, conaffinity=0, rgba=[0.9, 0.5, 0.1, 1])
    with callbacks.suspended():
        return s.compile()


class SerialArmPlant(MujocoPlant):
    """MuJoCo plant of a serial manipulator (see the module docstring for the options)."""

    def __init__(self, spec: SerialArmSpec, payload_mass: float = 0.0, inertia_scale=None,
                 ctrl_limits=None, disturbance: Callable[[float], np.ndarray] | None = None, *,
                 friction: JointFriction | None = None, model: mujoco.MjModel | None = None,
                 extra_joints: tuple[str, ...] = (), actuators: tuple[str, ...] | None = None,
                 friction_joints: tuple[str, ...] | None = None):
        """``model``: an already built (and edited) model of ``spec`` (with the friction field
        if ``friction`` needs it); ``extra_joints``: joints measured after the links (the elastic
        arm's rotors); ``actuators``: the actuators, when they are not the link joints' motors;
        ``friction_joints``: the joints ``friction`` acts on (default: the links)."""
        self.spec = spec
        sigmoid = isinstance(friction, SigmoidFriction)  # a callback of ours (dry: MuJoCo's own)
        if model is None:
            model = build_model(spec, payload_mass, inertia_scale, friction_field=sigmoid)
        if friction is not None:
            dofs = [int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)])
                    for j in (friction_joints or spec.joints)]
            if len(friction) != len(dofs):
                raise ValueError(f"friction for {len(friction)} joints, the plant has {len(dofs)}")
            if not sigmoid:
                joint_friction.apply_dry(model, dofs, friction)
        super().__init__(model, [*spec.joints, *extra_joints], list(actuators or spec.joints), ctrl_limits)
        self.friction = friction
        self._open = sigmoid  # its callback is registered until close()
        if sigmoid:
            joint_friction.install_sigmoid(model, dofs, friction)
        self.disturbance = disturbance
        self._links = self.dof_index[: len(spec.joints)]
        self._bodies = [int(model.jnt_bodyid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)])
                        for j in spec.joints]
        self._base = int(model.body_parentid[self._bodies[0]])

    @property
    def disturbed_dofs(self) -> np.ndarray:
        return self._links

    def applied_force(self, time: float) -> np.ndarray | None:
        return None if self.disturbance is None else self.disturbance(time)

    def force_source(self) -> object:
        return self if self.disturbance is None else self.disturbance  # a function of time alone

    def close(self) -> None:
        """Remove the friction callback, if any (idempotent)."""
        if self._open:
            callbacks.unregister(self.model)
            self._open = False

    def without_callbacks(self) -> SerialArmPlant:
        """The same model without the sigmoid friction's callback (for benchmarks)."""
        if not self._open:
            return self
        return SerialArmPlant(self.spec, model=copy.copy(self.model), ctrl_limits=None)

    def step(self, substeps: int = 1) -> bool:
        force = self.applied_force(self.data.time)  # held over the step, as a batch holds it
        if force is not None:
            self.data.qfrc_applied[self._links] = force
        return super().step(substeps)

    def draw(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The robot as a polyline base-joints-tool (N, n + 2, 3) and the tool point (N, 3) [m]."""
        points = self.chain_points(q)
        return points, points[:, -1]

    def inertial_parameters(self, model) -> np.ndarray:
        """The plant's true inertial parameters (payload and inertia scaling included), 10 per
        joint of the Pinocchio ``model`` in its order and frames (Pinocchio's
        ``toDynamicParameters``): each joint's body with the bodies welded to it, from MuJoCo's
        masses, centres of mass and inertias. Meaningful where ``model`` is built from the same
        file, so that its joint frames are MuJoCo's body frames (the tests check the mass
        matrices agree)."""
        import pinocchio as pin

        def matrix(quat) -> np.ndarray:
            out = np.zeros(9)
            mujoco.mju_quat2Mat(out, np.asarray(quat, float))
            return out.reshape(3, 3)

        m, out = self.model, []
        for name in model.names[1:]:
            root = int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)])
            total, stack = pin.Inertia.Zero(), [(root, pin.SE3.Identity())]
            while stack:  # the joint's body and the bodies welded to it
                b, pose = stack.pop()
                rot = matrix(m.body_iquat[b])
                total += pose.act(pin.Inertia(float(m.body_mass[b]), np.array(m.body_ipos[b]),
                                              rot @ np.diag(m.body_inertia[b]) @ rot.T))
                stack += [(c, pose * pin.SE3(matrix(m.body_quat[c]), np.array(m.body_pos[c])))
                          for c in range(1, m.nbody) if m.body_parentid[c] == b and m.body_jntnum[c] == 0]
            out.append(total.toDynamicParameters())
        return np.concatenate(out)

    def chain_points(self, q: np.ndarray) -> np.ndarray:
        """World positions [m] of the base, each joint's body and the tool point for each row of
        ``q``: shape (N, n + 2, 3). Uses a scratch ``MjData``; the plant's state is untouched."""
        q = np.atleast_2d(q)
        scratch = mujoco.MjData(self.model)
        tool = np.asarray(self.spec.tool)
        out = np.empty((len(q), len(self._bodies) + 2, 3))
        for k, qk in enumerate(q):
            scratch.qpos[self.qpos_index[: len(qk)]] = qk  # the links (and any extra joints)
            mujoco.mj_kinematics(self.model, scratch)
            out[k, 0] = scratch.xpos[self._base]
            out[k, 1:-1] = scratch.xpos[self._bodies]
            out[k, -1] = scratch.xpos[self._bodies[-1]] + scratch.xmat[self._bodies[-1]].reshape(3, 3) @ tool
        return out
