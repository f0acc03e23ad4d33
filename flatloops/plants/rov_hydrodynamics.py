r"""The BlueROV2's hydrodynamics in MuJoCo: a passive-force callback that solves Fossen's
equations for the body's acceleration and makes MuJoCo's rigid body reach exactly it.

MuJoCo simulates one rigid body on a free joint (``assets/rov.xml``): world frame NED (gravity
along +z), body frame FRD with its origin at the centre of gravity, so that its dynamics are

.. math::

    m \dot{\bar v} = P_f + R\,\tau_{f} + m g_{w}, \qquad
    I \dot\omega + \omega \times I\omega = P_m + \tau_m

(:math:`\bar v` = ``qvel[0:3]``, the world-frame velocity of the origin; :math:`\omega` =
``qvel[3:6]``, body frame; :math:`\tau = B f` the thrust MuJoCo's eight site motors apply).
The callback computes Fossen's acceleration

.. math::

    \dot\nu = M^{-1}\big[\tau + \tau_e - C_{RB}(\nu)\nu - C_A(\nu_r)\nu_r - D(\nu_r)\nu_r
        + g_r(\eta) + M_A \dot\nu_c\big]

with :math:`M = M_{RB} + M_A` (diagonal), :math:`\nu_r = \nu - \nu_c` the velocity relative to a
constant, irrotational current :math:`\nu_c = (R^T c_w, 0)` (so :math:`\dot\nu_c = (-\omega
\times R^T c_w, 0)`), :math:`g_r` the restoring force of weight and buoyancy, :math:`\tau_e` the
wave-like force (world-frame force, body-frame moment), and adds the generalized force that
gives MuJoCo's body that acceleration:

.. math::

    P_f = R\,(m(\dot v + \omega \times v) - \tau_f) - m g_w, \qquad
    P_m = I\dot\omega + \omega \times I\omega - \tau_m

(:math:`\dot{\bar v} = R(\dot v + \omega \times v)`). The thrust in Fossen's :math:`\tau` is
what the thrusters deliver: ``ctrl`` clipped to ``ctrlrange`` (MuJoCo calls the callback before
it computes actuator forces, with the same ``ctrl``), with a failed thruster delivering nothing
from its failure time; the thrust subtracted is what MuJoCo's motors apply (every thruster), so
that a failure is a fault the controller is not told of.

This module is the reference implementation, in plain Python floats (NumPy inside a callback
that runs four times per RK4 step costs milliseconds); ``flatloops/native/rov_hydrodynamics.c``
is the same arithmetic in C, bitwise (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from flatloops.errors import InvalidParameter
from flatloops.parameters.rov import THRUSTERS, ROVParameters, allocation_matrix

ACTUATORS = tuple(f"T{i + 1}" for i in range(THRUSTERS))


@dataclass(frozen=True)
class Waves:
    """A wave-like force: world-frame force (Fx, Fy, Fz) [N] and body-frame moment (K, M, N)
    [N m], one sinusoid per component, ``amplitude[i] * sin(2 pi t / period[i] + phase[i])``."""

    amplitude: tuple[float, float, float, float, float, float]
    period: tuple[float, float, float, float, float, float]
    phase: tuple[float, float, float, float, float, float] = (0.0,) * 6

    def __post_init__(self):
        for name in ("amplitude", "period", "phase"):
            value = getattr(self, name)
            if len(value) != 6 or not all(math.isfinite(x) for x in value):
                raise InvalidParameter(f"waves {name} must be 6 finite numbers, got {value!r}")
        if not all(p > 0 for p in self.period):
            raise InvalidParameter(f"waves period must be > 0 s, got {self.period!r}")

    def __call__(self, t: float) -> tuple[float, ...]:
        return tuple(a * math.sin(2 * math.pi * t / p + f)
                     for a, p, f in zip(self.amplitude, self.period, self.phase, strict=True))


@dataclass(frozen=True)
class ThrusterFailure:
    """Thruster ``thruster`` (1..8) delivers nothing from ``time`` [s] on."""

    thruster: int
    time: float

    def __post_init__(self):
        if not (isinstance(self.thruster, int) and 1 <= self.thruster <= THRUSTERS):
            raise InvalidParameter(f"failed thruster {self.thruster!r} is not allowed: it must be "
                                   f"1..{THRUSTERS}")
        if not (math.isfinite(self.time) and self.time >= 0):
            raise InvalidParameter(f"thruster failure time {self.time!r} s is not allowed: it must be >= 0")


def model_thrusters(model: mujoco.MjModel) -> tuple[list[tuple[float, ...]], list[tuple[float, ...]]]:
    """The positions [m] and axes of actuators ``T1`` .. ``T8`` in the body frame, as the
    compiled model has them: each site's position and each motor's gear (sites fixed in the
    body, unrotated: the gear is the body-frame axis)."""
    positions, axes = [], []
    for name in ACTUATORS:
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        positions.append(tuple(float(c) for c in model.site_pos[int(model.actuator_trnid[a, 0])]))
        axes.append(tuple(float(c) for c in model.actuator_gear[a, :3]))
    return positions, axes


def model_allocation(model: mujoco.MjModel) -> tuple[tuple[float, ...], ...]:
    """The allocation matrix as MuJoCo applies it
    (:func:`~flatloops.parameters.rov.allocation_matrix` of the compiled model's thrusters)."""
    return allocation_matrix(*model_thrusters(model))


class ROVHydrodynamics:
    """The passive-force callback of one ROV model (module docstring).

    Args:
        model: the compiled ``rov.xml`` (kept, so its address stays this model's).
        params: the plant's parameters (may differ from the controller's).
        current: constant world-frame (NED) water velocity [m/s].
        waves: a :class:`Waves` force, or None.
        failure: a :class:`ThrusterFailure`, or None.
    """

    def __init__(self, model: mujoco.MjModel, params: ROVParameters, current=(0.0, 0.0, 0.0),
                 waves: Waves | None = None, failure: ThrusterFailure | None = None):
        self.model, self.params = model, params
        self.current = tuple(float(c) for c in current)
        if len(self.current) != 3 or not all(math.isfinite(c) for c in self.current):
            raise InvalidParameter(f"current must be 3 finite numbers [m/s], got {current!r}")
        self.waves, self.failure = waves, failure
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hull")
        mass, inertia = float(model.body_mass[body]), tuple(float(i) for i in model.body_inertia[body])
        if abs(mass - params.mass) > 1e-12 or any(
                abs(a - b) > 1e-12 for a, b in zip(inertia, params.inertia, strict=True)):
            raise InvalidParameter(f"the MJCF hull has mass {mass:g} kg and inertia {inertia}; the "
                                   f"parameters "
                                   f"say {params.mass:g} kg and {params.inertia}")
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "free")
        self.qpos_adr, self.dof_adr = int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])
        self.actuators = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in ACTUATORS)
        self.ranges = tuple(
            (float(model.actuator_ctrlrange[a][0]), float(model.actuator_ctrlrange[a][1]))
            if model.actuator_ctrllimited[a] else (-math.inf, math.inf) for a in self.actuators)
        self.allocation = model_allocation(model)
        self.gravity = tuple(float(g) for g in model.opt.gravity)
        p = params
        self.inertia_diagonal = p.inertia_diagonal
        # every constant of the callback, as plain floats
        self._constants = (p.mass, tuple(p.inertia), tuple(p.added_mass), tuple(p.linear_damping),
                           tuple(p.quadratic_damping), p.weight, p.buoyancy, tuple(p.buoyancy_centre),
                           self.inertia_diagonal)

    def delivered(self, ctrl, time: float) -> tuple[list[float], list[float]]:
        """``(applied, delivered)`` thrusts [N]: what MuJoCo's motors apply (``ctrl`` clipped to
        ``ctrlrange``) and what the water feels (the same, the failed thruster at 0 from its
        failure time)."""
        applied = [min(max(ctrl[a], lo), hi) for a, (lo, hi) in zip(self.actuators, self.ranges, strict=True)]
        delivered = list(applied)
        if self.failure is not None and time >= self.failure.time:
            delivered[self.failure.thruster - 1] = 0.0
        return applied, delivered

    def acceleration(self, qpos, qvel, delivered, time: float) -> tuple[list, list, list, list]:
        """Fossen's body acceleration :math:`\\dot\\nu` at ``qpos`` (7: position, quaternion w x y
        z), ``qvel`` (6: MuJoCo's free-joint velocity) with thrusts ``delivered`` [N]; also the
        rotation R (3 x 3, rows), v and omega (body frame)."""
        (mass, inertia, added, lin, quad, weight, buoyancy, rb, diag) = self._constants
        qw, qx, qy, qz = qpos[3], qpos[4], qpos[5], qpos[6]
        R = _rotation(qw, qx, qy, qz)
        vw = qvel[0:3]
        v = [R[0][i] * vw[0] + R[1][i] * vw[1] + R[2][i] * vw[2] for i in range(3)]  # R^T vbar
        w = [qvel[3], qvel[4], qvel[5]]
        c = self.current
        vc = [R[0][i] * c[0] + R[1][i] * c[1] + R[2][i] * c[2] for i in range(3)]  # R^T c
        vr = [v[0] - vc[0], v[1] - vc[1], v[2] - vc[2]]
        # thrust and the wave force, body frame
        B = self.allocation
        tau = _thrust(B, delivered)
        if self.waves is not None:
            e = self.waves(time)
            for i in range(3):
                tau[i] += R[0][i] * e[0] + R[1][i] * e[1] + R[2][i] * e[2]
                tau[3 + i] += e[3 + i]
        # restoring: weight along +z (NED), buoyancy along -z, at the centre of buoyancy
        fg = [R[2][0] * weight, R[2][1] * weight, R[2][2] * weight]
        fb = [-R[2][0] * buoyancy, -R[2][1] * buoyancy, -R[2][2] * buoyancy]
        mb = _cross(rb, fb)
        # Coriolis of the rigid body (origin at the centre of gravity) and of the added mass
        Iw = [inertia[0] * w[0], inertia[1] * w[1], inertia[2] * w[2]]
        crb_f = _cross(w, [mass * v[0], mass * v[1], mass * v[2]])
        crb_m = _cross(w, Iw)
        a1 = [added[0] * vr[0], added[1] * vr[1], added[2] * vr[2]]
        a2 = [added[3] * w[0], added[4] * w[1], added[5] * w[2]]
        ca_f = _cross(w, a1)
        ca_m1, ca_m2 = _cross(vr, a1), _cross(w, a2)
        nur = [vr[0], vr[1], vr[2], w[0], w[1], w[2]]
        damping = [lin[i] * nur[i] + quad[i] * abs(nur[i]) * nur[i] for i in range(6)]
        dvc = _cross(vc, w)  # d/dt (R^T c) = -w x R^T c = R^T c x w
        rhs = [tau[i] - crb_f[i] - ca_f[i] - damping[i] + fg[i] + fb[i] + added[i] * dvc[i] for i in range(3)]
        rhs += [tau[3 + i] - crb_m[i] - ca_m1[i] - ca_m2[i] - damping[3 + i] + mb[i] for i in range(3)]
        nu_dot = [rhs[i] / diag[i] for i in range(6)]
        return nu_dot, R, v, w

    def generalized_force(self, qpos, qvel, ctrl, time: float) -> list[float]:
        """The force on the free joint's six dofs [N world, N m body] that the callback adds."""
        applied, delivered = self.delivered(ctrl, time)
        nu_dot, R, v, w = self.acceleration(qpos, qvel, delivered, time)
        mass, inertia = self._constants[0], self._constants[1]
        B = self.allocation
        tau = _thrust(B, applied)
        wv = _cross(w, v)
        body = [mass * (nu_dot[i] + wv[i]) - tau[i] for i in range(3)]
        g = self.gravity
        force = [R[i][0] * body[0] + R[i][1] * body[1] + R[i][2] * body[2] - mass * g[i] for i in range(3)]
        Iw = [inertia[0] * w[0], inertia[1] * w[1], inertia[2] * w[2]]
        gyro = _cross(w, Iw)
        moment = [inertia[i] * nu_dot[3 + i] + gyro[i] - tau[3 + i] for i in range(3)]
        return force + moment

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        q, d = self.qpos_adr, self.dof_adr
        qpos, qvel = data.qpos.tolist(), data.qvel.tolist()
        frc = self.generalized_force(qpos[q:q + 7], qvel[d:d + 6], data.ctrl.tolist(), data.time)
        passive = data.qfrc_passive
        for i in range(6):
            passive[d + i] += frc[i]


def _thrust(B, f) -> list[float]:
    """:math:`B f`, summed left to right from 0 (as the C callback; not ``sum``, which
    compensates since Python 3.12)."""
    out = []
    for row in B:
        total = 0.0
        for i in range(THRUSTERS):
            total += row[i] * f[i]
        out.append(total)
    return out


def _cross(a, b) -> list[float]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _rotation(qw: float, qx: float, qy: float, qz: float) -> list[list[float]]:
    """Body-to-world rotation (rows) of the unit quaternion (w, x, y, z), normalised first as
    MuJoCo does."""
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw, qx, qy, qz = qw / norm, qx / norm, qy / norm, qz / norm
    return [
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
        [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
        [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
    ]
