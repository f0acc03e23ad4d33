r"""Parameters of the six-degree-of-freedom BlueROV2 Heavy (Fossen's model, NED world, FRD body).

.. math::

    (M_{RB} + M_A)\,\dot\nu + C_{RB}(\nu)\,\nu + C_A(\nu_r)\,\nu_r + D(\nu_r)\,\nu_r + g(\eta)
        = \tau = B f

with :math:`\nu = (u, v, w, p, q, r)` the body-frame velocity, :math:`\nu_r` its value relative
to the water, :math:`f` the eight thrusts [N] and :math:`B` (6 x 8) the allocation matrix of
their geometry. The centre of gravity is the body origin; every matrix is diagonal there
(:math:`M_{RB} = \mathrm{diag}(m, m, m, I_{xx}, I_{yy}, I_{zz})`, :math:`M_A = \mathrm{diag}
(X_{\dot u}, \dots, N_{\dot r})`, :math:`D = \mathrm{diag}(D_l) + \mathrm{diag}(D_q |\nu|)`).

Source: M. von Benzon, F. F. Sorensen, E. Uth, J. Jouffroy, J. Liniger, S. Pedersen, "An
Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 10
(2022) 1898, Table 1 (the source of the planar AUV too). The thruster geometry is the Heavy
configuration of that paper; the thrust limit, +-40 N, its thrust map's.

The allocation matrix is computed from the positions and axes (:func:`allocation_matrix`): the
horizontal thrusters sit 8.5 cm below the centre of gravity, which gives them +-0.060 N m/N in
the roll and pitch rows, where the published matrix rounds to zeros. The plant and the
controller's model both use the computed matrix: it is what a thruster at that position does
(the MJCF's sites are the same positions and axes, and a test reads the matrix back from the
compiled model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from flatloops.errors import InvalidParameter

S = math.sqrt(0.5)

#: thruster positions in the body frame (FRD, from the centre of gravity) [m], T1..T8
THRUSTER_POSITIONS = (
    (0.156, 0.111, 0.085), (0.156, -0.111, 0.085), (-0.156, 0.111, 0.085), (-0.156, -0.111, 0.085),
    (0.120, 0.218, 0.0), (0.120, -0.218, 0.0), (-0.120, 0.218, 0.0), (-0.120, -0.218, 0.0),
)
#: thruster axes in the body frame (unit vectors: the direction of positive thrust)
THRUSTER_AXES = (
    (S, -S, 0.0), (S, S, 0.0), (-S, -S, 0.0), (-S, S, 0.0),
    (0.0, 0.0, -1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, -1.0),
)
THRUST_LIMIT = 40.0  #: ``|f_i| <= 40`` N (the thrust map of von Benzon et al.; T200 at 16 V: 51.5 / 40.2 N)
THRUSTERS = 8


def allocation_matrix(positions=THRUSTER_POSITIONS, axes=THRUSTER_AXES) -> tuple[tuple[float, ...], ...]:
    """:math:`B` (6 rows, one column per thruster): column i is :math:`(d_i, r_i \\times d_i)`,
    the force [N] and moment [N m] per newton of thrust i, in the body frame."""
    columns = []
    for (x, y, z), (dx, dy, dz) in zip(positions, axes, strict=True):
        columns.append((dx, dy, dz, y * dz - z * dy, z * dx - x * dz, x * dy - y * dx))
    return tuple(tuple(c[row] for c in columns) for row in range(6))


_TRIPLES = ("inertia", "buoyancy_centre")
_SIXES = ("added_mass", "linear_damping", "quadratic_damping")


@dataclass(frozen=True)
class ROVParameters:
    """The vehicle's rigid body, hydrodynamics and hydrostatics (module docstring).

    Attributes:
        mass [kg]: rigid-body mass m (13.5).
        inertia [kg m^2]: I_xx, I_yy, I_zz about the centre of gravity (0.26, 0.23, 0.37).
        added_mass: X_u', Y_v', Z_w' [kg], K_p', M_q', N_r' [kg m^2] (6.3567, 7.1206, 18.6863,
            0.189, 0.135, 0.2215; the rotational ones published to three digits).
        linear_damping: X_u, Y_v, Z_w [kg/s], K_p, M_q, N_r [kg m^2/s] (13.7, 0, 33.0, 0, 0.8, 0).
        quadratic_damping: X_u|u|, ... [kg/m], K_p|p|, ... [kg m^2] (141, 217, 190, 1.19, 0.47, 1.5).
        volume [m^3]: displaced volume V (0.0134: W - B = +0.98 N, it sinks slowly).
        density [kg/m^3]: water density (1000, fresh water).
        gravity [m/s^2]: 9.81.
        buoyancy_centre [m]: the centre of buoyancy in the body frame (0, 0, -0.01): 1 cm above
            the centre of gravity (FRD: z down), which is all the righting moment there is.
    """

    mass: float = 13.5
    inertia: tuple[float, float, float] = (0.26, 0.23, 0.37)
    added_mass: tuple[float, ...] = (6.3567, 7.1206, 18.6863, 0.189, 0.135, 0.2215)
    linear_damping: tuple[float, ...] = (13.7, 0.0, 33.0, 0.0, 0.8, 0.0)
    quadratic_damping: tuple[float, ...] = (141.0, 217.0, 190.0, 1.19, 0.47, 1.5)
    volume: float = 0.0134
    density: float = 1000.0
    gravity: float = 9.81
    buoyancy_centre: tuple[float, float, float] = (0.0, 0.0, -0.01)

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            size = 3 if f.name in _TRIPLES else 6 if f.name in _SIXES else 0
            values = value if size else (value,)
            if size and (not isinstance(value, tuple) or len(value) != size):
                raise InvalidParameter(f"ROV parameter {f.name} must have {size} entries, got {value!r}")
            for x in values:
                if not isinstance(x, (int, float)) or not math.isfinite(x):
                    raise InvalidParameter(f"ROV parameter {f.name} must be finite, got {value!r}")
                if f.name != "buoyancy_centre" and (x < 0 or (x == 0 and f.name in (
                        "mass", "inertia", "volume", "density"))):
                    raise InvalidParameter(f"ROV parameter {f.name} must be > 0 (>= 0 for damping and added "
                                           f"mass), got {value!r}")

    @property
    def weight(self) -> float:
        """W = m g [N]."""
        return self.mass * self.gravity

    @property
    def buoyancy(self) -> float:
        """B = rho g V [N]."""
        return self.density * self.gravity * self.volume

    @property
    def inertia_diagonal(self) -> tuple[float, ...]:
        """The diagonal of :math:`M_{RB} + M_A` [kg, kg m^2]."""
        rigid = (self.mass,) * 3 + tuple(self.inertia)
        return tuple(a + b for a, b in zip(rigid, self.added_mass, strict=True))

    def scaled(self, added_mass=(1.0,) * 6, linear_damping=(1.0,) * 6, quadratic_damping=(1.0,) * 6,
               volume: float | None = None) -> ROVParameters:
        """These parameters with the added mass and dampings scaled per axis (a mismatch)."""
        def times(a, b):
            return tuple(float(x * y) for x, y in zip(a, b, strict=True))

        return replace(self, added_mass=times(self.added_mass, added_mass),
                       linear_damping=times(self.linear_damping, linear_damping),
                       quadratic_damping=times(self.quadratic_damping, quadratic_damping),
                       volume=self.volume if volume is None else float(volume))

    def terminal_sink_speed(self) -> float:
        """The steady heave speed [m/s] at which the damping carries W - B, level and at rest
        otherwise: :math:`Z_w w + Z_{w|w|} w |w| = W - B`."""
        excess = self.weight - self.buoyancy
        zw, zww = self.linear_damping[2], self.quadratic_damping[2]
        speed = abs(excess)
        root = (-zw + math.sqrt(zw * zw + 4 * zww * speed)) / (2 * zww) if zww else speed / zw
        return math.copysign(root, excess)


BLUEROV2_HEAVY_6DOF = ROVParameters()
