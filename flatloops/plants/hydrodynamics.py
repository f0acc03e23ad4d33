r"""The AUV's hydrodynamics in MuJoCo: a passive-force callback that makes the plant obey Eq. 47.

MuJoCo simulates the rigid hull: with the joints of ``assets/auv.xml`` (slide x, y, heave and a
yaw hinge through the centre of mass) its dynamics are :math:`m \ddot x = Q_x`,
:math:`m \ddot y = Q_y`, :math:`m \ddot z = Q_z - m g`, :math:`I_{zz} \ddot\psi = Q_\psi`, one mass
for every direction. Eq. 47 has :math:`M_u \ne M_v` (added mass), the Coriolis terms of the added
mass, the Munk moment :math:`(M_u - M_v) u v` and the damping. The callback adds the generalized
force :math:`P` that turns the first into the second:

.. math::

    \dot\nu^{47} &= \text{Eq. 47 at } (\nu, F) \qquad \nu = (u, v, r),\ F = (F_u, F_v, F_r) \\
    P_{body} &= \big(m(\dot u^{47} - v r) - F_u,\; m(\dot v^{47} + u r) - F_v,\;
                I_{zz} \dot r^{47} - F_r\big)

rotated into the world frame for the x and y slides (:math:`m(\dot u - v r, \dot v + u r)` is the
rigid body's acceleration in body axes). Because added mass multiplies the *acceleration*, the
force depends on the thrust: the callback reads it from ``data.ctrl`` (MuJoCo calls it before it
computes the actuator forces, with the same ``ctrl``, and at every RK4 stage with that stage's
state), clipped to ``ctrlrange`` where one is set. With this the MuJoCo trajectory matches an
independent integration of Eq. 47 to about 1e-12 (tested).

Heave is passive: :math:`(m + Z_{\dot w}) \dot w = B(z) - m g - Z_w w - Z_{w|w|} w|w|` with
Archimedes' buoyancy :math:`B = \rho g V_{sub}(z)`, the displaced volume spread evenly over the
frame's height (fully submerged below :math:`z = -h/2`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import mujoco

from flatloops.errors import InvalidParameter
from flatloops.parameters.auv import AUVParameters


@dataclass(frozen=True)
class HeaveParameters:
    """The passive heave axis and buoyancy (BlueROV2 Heavy, von Benzon et al. 2022).

    Attributes:
        added_mass [kg]: Z_w' (18.6863).
        Zw [kg/s], Zww [kg/m]: linear (33.0) and quadratic (190.0) heave damping.
        volume [m^3]: displaced volume (0.0135: mass / density, trimmed neutral).
        height [m]: frame height over which the volume is spread (0.254).
        density [kg/m^3]: water density (fresh water, 1000).
    """

    added_mass: float = 18.6863
    Zw: float = 33.0
    Zww: float = 190.0
    volume: float = 0.0135
    height: float = 0.254
    density: float = 1000.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            positive = f.name in ("volume", "height", "density")
            if not math.isfinite(value) or value < 0 or (positive and value == 0):
                rule = "> 0" if positive else ">= 0"
                raise InvalidParameter(f"heave parameter {f.name} must be finite and {rule}, got {value!r}")


@dataclass(frozen=True)
class Sinusoids:
    """A world-frame force (Fx [N], Fy [N], N [N m]) of one sinusoid per axis:
    ``amplitude[i] * sin(2 pi t / period[i])``, or ``cos`` where ``cosine[i]``."""

    amplitude: tuple[float, float, float]
    period: tuple[float, float, float]
    cosine: tuple[bool, bool, bool] = (False, False, False)

    def __call__(self, t: float) -> tuple[float, float, float]:
        out = []
        for a, p, c in zip(self.amplitude, self.period, self.cosine, strict=True):
            phase = 2 * math.pi * t / p
            out.append(a * (math.cos(phase) if c else math.sin(phase)))
        return out[0], out[1], out[2]


class Hydrodynamics:
    r"""The passive-force callback of one AUV model (see the module docstring).

    Args:
        model: the compiled ``auv.xml`` (it is kept, so its address stays this model's).
        params: the plant's Eq. 47 parameters (may differ from the controller's).
        heave: heave and buoyancy parameters.
        buoyancy: False switches Archimedes' force off (the hull then sinks).
        current: a constant, irrotational ocean current (x, y) [m/s] in the world frame; it
            enters the damping through the relative velocity :math:`\nu - \nu_c`.
        external_force: world-frame force (Fx [N], Fy [N], N [N m]) as a function of time [s]
            (an environmental disturbance); it acts on the hull with its added mass.
    """

    def __init__(self, model: mujoco.MjModel, params: AUVParameters,
                 heave: HeaveParameters | None = None, buoyancy: bool = True,
                 current: tuple[float, float] = (0.0, 0.0),
                 external_force: Callable[[float], tuple[float, float, float]] | None = None):
        self.model = model
        self.params = params
        self.heave = heave or HeaveParameters()
        self.buoyancy = buoyancy
        self.current = (float(current[0]), float(current[1]))
        self.external_force = external_force
        hull = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hull")
        self.mass = float(model.body_mass[hull])
        self.inertia_z = float(model.body_inertia[hull][2])
        for name, total, rigid in (("Mu", params.Mu, self.mass), ("Mv", params.Mv, self.mass),
                                   ("Mr", params.Mr, self.inertia_z)):
            if total < rigid:
                raise InvalidParameter(
                    f"{name} = {total:g} is below the hull's rigid-body value {rigid:g}: "
                    "added mass cannot be negative")
        self.gravity = -float(model.opt.gravity[2])

        def dof(joint: str) -> int:
            return int(model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)])

        def qpos(joint: str) -> int:
            return int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint)])

        self.dofs = (dof("x"), dof("y"), dof("heave"), dof("yaw"))
        self.qpos_heave, self.qpos_yaw = qpos("heave"), qpos("yaw")
        self.actuators = tuple(
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in ("surge", "sway", "yaw"))
        self.ranges = tuple(
            tuple(model.actuator_ctrlrange[a]) if model.actuator_ctrllimited[a] else None
            for a in self.actuators)

        p, h = params, self.heave
        # every constant the callback needs, as plain floats (it runs 4 times per RK4 step)
        self._constants = (p.Mu, p.Mv, p.Mr, p.Xu, p.Yv, p.Nr, p.Du, p.Dv, p.Dr, self.mass,
                           self.inertia_z, self.mass * self.gravity,
                           h.density * self.gravity * h.volume if buoyancy else 0.0,
                           h.height, h.Zw, h.Zww, self.mass + h.added_mass)
        self._clipped = any(r is not None for r in self.ranges)

    def thrust(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """Body-frame thrust (Fu [N], Fv [N], Fr [N m]) as the actuators will apply it."""
        ctrl = data.ctrl.tolist()
        out = [ctrl[a] for a in self.actuators]
        for i, limits in enumerate(self.ranges):
            if limits is not None:
                out[i] = min(max(out[i], limits[0]), limits[1])
        return out[0], out[1], out[2]

    def generalized_force(self, qpos_heave: float, psi: float, xd: float, yd: float, zd: float,
                          r: float, fu: float, fv: float, fr: float, extra=(0.0, 0.0, 0.0),
                          current=(0.0, 0.0)) -> tuple[float, float, float, float]:
        """The force on the (x, y, heave, yaw) joints [N, N, N, N m] that the callback adds, at
        heave position ``qpos_heave`` [m] (surface at 0), heading ``psi`` [rad], world velocities
        ``xd, yd, zd`` [m/s], yaw rate ``r`` [rad/s] and body thrust ``fu, fv`` [N], ``fr`` [N m].
        ``extra`` is a world-frame force (Fx, Fy, N) that MuJoCo does not apply itself and
        ``current`` the world-frame water velocity (x, y) [m/s] for the damping.
        The submerged volume is ``volume`` x clip(1/2 - z / height, 0, 1)."""
        (mu, mv, mr, xu, yv, nr, du_, dv_, dr_, m, iz, weight, lift_full, height, zw, zww,
         m_heave) = self._constants
        c, s = math.cos(psi), math.sin(psi)
        u, v = c * xd + s * yd, -s * xd + c * yd
        ur, vr = u - (c * current[0] + s * current[1]), v - (-s * current[0] + c * current[1])
        eu, ev = c * extra[0] + s * extra[1], -s * extra[0] + c * extra[1]
        du = (mv * v * r - xu * ur - du_ * ur * abs(ur) + fu + eu) / mu
        dv = (-mu * u * r - yv * vr - dv_ * vr * abs(vr) + fv + ev) / mv
        dr = ((mu - mv) * u * v - nr * r - dr_ * r * abs(r) + fr + extra[2]) / mr
        pu, pv = m * (du - v * r) - fu, m * (dv + u * r) - fv
        lift = lift_full * min(max(0.5 - qpos_heave / height, 0.0), 1.0)
        dw = (lift - weight - zw * zd - zww * zd * abs(zd)) / m_heave
        return c * pu - s * pv, s * pu + c * pv, m * dw + weight, iz * dr - fr

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        ix, iy, iz, ipsi = self.dofs
        qpos, qvel = data.qpos.tolist(), data.qvel.tolist()
        if self._clipped:
            fu, fv, fr = self.thrust(data)
        else:
            ctrl = data.ctrl.tolist()
            fu, fv, fr = ctrl[self.actuators[0]], ctrl[self.actuators[1]], ctrl[self.actuators[2]]
        extra = self.external_force(data.time) if self.external_force is not None else (0.0, 0.0, 0.0)
        fx, fy, fz, fpsi = self.generalized_force(qpos[self.qpos_heave], qpos[self.qpos_yaw], qvel[ix],
                                                  qvel[iy], qvel[iz], qvel[ipsi], fu, fv, fr, extra,
                                                  self.current)
        qfrc = data.qfrc_passive
        qfrc[ix] += fx
        qfrc[iy] += fy
        qfrc[iz] += fz
        qfrc[ipsi] += fpsi
