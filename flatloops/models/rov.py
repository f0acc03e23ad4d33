r"""The BlueROV2 Heavy in six degrees of freedom as the controller sees it (Fossen's model).

.. math::

    \dot\eta = J(\eta)\,\nu, \qquad
    \dot\nu = \underbrace{M^{-1}\big(-C_{RB}(\nu)\nu - C_A(\nu)\nu - D(\nu)\nu + g_r(\eta)\big)}_{f(x)}
        + \underbrace{M^{-1}}_{g}\,\tau, \qquad \tau = B u

with :math:`x_{13} = \eta = (x, y, z, \phi, \theta, \psi)` [m, rad] (NED, Euler zyx),
:math:`x_{46} = \nu = (u, v, w, p, q, r)` [m/s, rad/s] (body FRD), :math:`u` the eight thrusts
[N] and :math:`\tau` the generalized force [N, N m] (:mod:`flatloops.plants.rov_hydrodynamics`
for the terms). Stage 1 is :class:`~flatloops.method.attitude.EulerKinematics`; stage 2 the
generalized force through the diagonal inertia, and the thrusts from an allocation
(:mod:`flatloops.method.allocation`): :meth:`ROVModel.input_for` is :math:`u = \mathrm{alloc}(M a - M f)`, so
every law written for :math:`u = g^{-1}(a - f)` runs on this vehicle unchanged, and
:meth:`ROVModel.allocate` turns any generalized force into thrusts (the PD's).

Built from its own :class:`~flatloops.parameters.rov.ROVParameters`, never from the plant: it
knows no current, no wave force and no thruster failure.
"""

from __future__ import annotations

import copy

import numpy as np

from flatloops.method.allocation import Allocation, make_allocation
from flatloops.method.attitude import EulerKinematics
from flatloops.method.columns import cos_sin, matvec
from flatloops.models.base import TriangularModel
from flatloops.models.compiled_columns import KernelModel, KernelStage1
from flatloops.parameters.rov import (
    BLUEROV2_HEAVY_6DOF,
    THRUST_LIMIT,
    THRUSTERS,
    ROVParameters,
    allocation_matrix,
)


class ROVModel(KernelModel, TriangularModel):
    """Controller-side ROV model with parameters ``params`` and allocation ``allocation``
    (``pinv`` or ``qp``) within thrust ``limits`` [N] (default: the nominal +-40 N)."""

    n = 6
    kernel = "rov_columns"  #: its columns arithmetic in C (flatloops.models.compiled_columns)
    input_method = "u = allocation(M (a - f)), closed form"
    columns = True  # entry by entry: batches step every copy in one call

    def __init__(self, params: ROVParameters = BLUEROV2_HEAVY_6DOF, allocation: str = "pinv",
                 limits=None):
        self.params = params
        self._compiled = self.lazy_kernel()  # the C columns kernel (KernelModel), made on first use
        self.stage1 = _EulerColumns(self._kernel)
        self.thrust_matrix = np.array(allocation_matrix())  #: B (6 x 8)
        self.limits = np.full(THRUSTERS, THRUST_LIMIT) if limits is None else np.array(limits, float)
        self.allocation_method = allocation
        self.allocation: Allocation = make_allocation(allocation, self.thrust_matrix, self.limits)
        p = params
        self.inertia = np.array(p.inertia_diagonal)  #: diagonal of M = M_RB + M_A
        self._diagonal = p.inertia_diagonal
        self._rigid = np.array([p.mass] * 3 + list(p.inertia))
        self._added = np.array(p.added_mass)
        self._linear, self._quadratic = np.array(p.linear_damping), np.array(p.quadratic_damping)

    def same_as(self, other) -> bool:
        """Same parameters and allocation method: copies of one batch share it, their thrust
        limits stacked per copy (:meth:`columns_of`)."""
        return (type(other) is type(self) and other.params == self.params
                and other.allocation_method == self.allocation_method)

    def columns_of(self, models: list[ROVModel]) -> ROVModel:
        """The model of a vectorised batch of ``models`` (one per copy, :meth:`same_as` this
        one): its allocation clips each column at its own copy's limits."""
        out = copy.copy(self)
        out.limits = np.stack([m.limits for m in models], axis=-1)
        out.allocation = self.allocation.columns_of([m.allocation for m in models])
        return out

    def with_allocation(self, method: str | None = None, limits=None) -> ROVModel:
        """This model with another allocation ``method`` and/or thrust ``limits`` [N]."""
        return ROVModel(self.params, self.allocation_method if method is None else method,
                        self.limits if limits is None else limits)

    def generalized_force(self, x13, x46, x46_dot) -> np.ndarray:
        """:math:`\\tau = M \\dot\\nu + C\\nu + D\\nu - g_r`: the force [N, N m] that gives
        :math:`\\dot\\nu` = ``x46_dot``."""
        inertia = self.inertia if np.ndim(x46_dot) == 1 else self.inertia[:, None]
        return inertia * (x46_dot - self.drift(x13, x46))

    def drift(self, x13, x46):
        """:math:`f(x)`, entry by entry (one run's vectors or columns, the same bits per copy)."""
        if np.ndim(x46) == 2 and self._kernel() is not None:
            return self._kernel().drift(x13, x46)
        p = self.params
        u, v, w, pr, qr, rr = x46
        m = p.mass
        ix, iy, iz = p.inertia
        xa, ya, za, ka, ma, na = p.added_mass
        lin, ang = (u, v, w), (pr, qr, rr)
        a1 = (xa * u, ya * v, za * w)
        a2 = (ka * pr, ma * qr, na * rr)
        c_force = _add(_cross(ang, (m * u, m * v, m * w)), _cross(ang, a1))
        c_moment = _add(_add(_cross(ang, (ix * pr, iy * qr, iz * rr)), _cross(lin, a1)), _cross(ang, a2))
        cf, sf = cos_sin(x13[3])
        ct, st = cos_sin(x13[4])
        down = (-st, ct * sf, ct * cf)  # the world's z axis in body coordinates
        excess, buoyancy = p.weight - p.buoyancy, p.buoyancy
        lift = (-buoyancy * down[0], -buoyancy * down[1], -buoyancy * down[2])
        restoring = (excess * down[0], excess * down[1], excess * down[2], *_cross(p.buoyancy_centre, lift))
        coriolis = (*c_force, *c_moment)
        nu = (u, v, w, pr, qr, rr)
        lin_d, quad_d, diagonal = p.linear_damping, p.quadratic_damping, self._diagonal
        return np.array([(restoring[i] - coriolis[i] - (lin_d[i] * nu[i] + quad_d[i] * abs(nu[i]) * nu[i]))
                         / diagonal[i] for i in range(6)])

    def input_gain(self, x13, x46):
        """:math:`g = M^{-1}`, the gain of the generalized force (6 x 6); the thrusts act
        through :math:`B`."""
        return np.diag(1.0 / self.inertia)

    def input_for(self, x13, x46, x46_dot):
        """The thrusts [N] that make stage 2 move at ``x46_dot``: the allocation of
        :math:`M(\\dot\\nu - f)`."""
        return self.allocation(self.generalized_force(x13, x46, x46_dot))

    def allocate(self, x13, x46, tau):
        return self.allocation(tau)

    def generalized_input(self, x13, x46, u):
        return matvec(self.thrust_matrix, u)

    def coupling_transpose(self, stage, x13, x46, z, states):
        return self.stage1.transpose(x13, z[0])[None]

    def for_limits(self, limits):
        """This model whose allocation keeps the thrusts within the run's ``limits`` [N]."""
        limits = np.asarray(limits, float)
        return self if np.array_equal(limits, self.limits) else self.with_allocation(limits=limits)


def _cross(a, b) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(a, b) -> tuple[float, float, float]:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


class _EulerColumns(KernelStage1, EulerKinematics):
    """:class:`~flatloops.method.attitude.EulerKinematics` whose columns go to the compiled
    kernel, its transpose too."""

    def transpose(self, x13, z):
        if np.ndim(z) == 2 and self._kernel() is not None:
            return self._kernel().transpose(x13, z)
        return super().transpose(x13, z)
