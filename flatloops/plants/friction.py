"""Joint friction in the plant (the ``friction`` scenario; the models of
:mod:`flatloops.parameters.friction`).

- :class:`~flatloops.parameters.friction.DryFriction`: MuJoCo's own mechanisms, set on the
  compiled model: ``dof_frictionloss`` (dry friction as a soft constraint: stiction included, no
  Stribeck) and ``dof_damping`` (viscous). Solver settings: the friction constraints' reference
  time constant is :data:`FRICTION_TIMECONST` (2 physics steps of 1 ms, the stiffest MuJoCo
  allows) and their impedance :data:`FRICTION_IMPEDANCE` (MuJoCo's default shape, raised to
  0.99). With MuJoCo's defaults (0.02 s; 0.9-0.95) a planar-arm joint at rest under 0.5-0.9 of
  its level crept at 3-26 mrad/s; with these, at 0.03-0.25 mrad/s (measured). The constraint
  stage then runs on every step (arms with no other constraint skip it:
  :func:`flatloops.plants.base.constraint_free`).
- :class:`~flatloops.parameters.friction.SigmoidFriction` (the Panda): a passive force of our own,
  the C callback ``flatloops/native/joint_friction.c`` (it runs inside MuJoCo's step, in a
  batch's threads too), with its parameters in the model's numeric field
  ``flatloops_friction``; the Python callback :func:`sigmoid_callback` is the reference and the
  fallback where no C compiler is found.
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np

from flatloops import native
from flatloops.parameters.friction import DryFriction, SigmoidFriction
from flatloops.plants import callbacks, native_hydrodynamics

FIELD = "flatloops_friction"
LAYOUT = 1
MAX_DOFS = 16  #: as in the C file
FIELD_SIZE = 2 + 5 * MAX_DOFS
#: the dry-friction constraints' solref: time constant [s] (2 steps of 1 ms) and damping ratio
FRICTION_TIMECONST = (0.002, 1.0)
#: their solimp: d0, d_width, width [m or rad], midpoint, power (MuJoCo's default, d at 0.99)
FRICTION_IMPEDANCE = (0.99, 0.99, 0.001, 0.5, 2.0)


def add_field(spec: mujoco.MjSpec) -> None:
    """Give ``spec`` the numeric field the C callback reads (zeros: no friction until filled)."""
    spec.add_numeric(name=FIELD, size=FIELD_SIZE)


def apply_dry(model: mujoco.MjModel, dofs, friction: DryFriction) -> None:
    """Set ``friction`` on ``dofs`` of ``model`` (before the plant decides whether its constraint
    stage can be skipped)."""
    dofs = np.asarray(dofs)
    model.dof_frictionloss[dofs] = friction.coulomb
    model.dof_damping[dofs] = friction.viscous
    model.dof_solref[dofs] = FRICTION_TIMECONST
    model.dof_solimp[dofs] = FRICTION_IMPEDANCE


def layout(dofs, friction: SigmoidFriction) -> list[float]:
    """The numeric field's contents, in the C file's order."""
    values = [float(LAYOUT), float(len(dofs))]
    for dof, p1, p2, p3, off in zip(dofs, friction.phi1, friction.phi2, friction.phi3, friction.offsets(),
                                    strict=True):
        values += [float(dof), p1, p2, p3, off]
    return values + [0.0] * (FIELD_SIZE - len(values))


def library() -> ctypes.CDLL | None:
    """The compiled callback, or None (announced once) when it cannot be built."""
    return native.load("joint_friction", ("-I" + native_hydrodynamics.include_dir(),), mujoco.__version__)


def sigmoid_callback(dofs, friction: SigmoidFriction):
    """The Python passive callback: ``qfrc_passive[dof] -= tau_f(qvel[dof])`` (the reference)."""
    dofs = [int(d) for d in dofs]

    def callback(model: mujoco.MjModel, data: mujoco.MjData) -> None:
        torque = friction.torque(data.qvel[dofs])
        for d, tau in zip(dofs, torque, strict=True):
            data.qfrc_passive[d] -= tau

    return callback


def install_sigmoid(model: mujoco.MjModel, dofs, friction: SigmoidFriction) -> bool:
    """Register the sigmoid friction of ``dofs`` for ``model`` (compiled with :func:`add_field`):
    the C callback where it can serve, else the Python one. True when the C one serves."""
    if len(dofs) > MAX_DOFS:
        raise ValueError(f"at most {MAX_DOFS} joints have sigmoid friction, got {len(dofs)}")
    function = native_hydrodynamics.install_layout(model, FIELD, layout(dofs, friction), library, "friction")
    return callbacks.register_preferring_native(model, sigmoid_callback(dofs, friction), function)
