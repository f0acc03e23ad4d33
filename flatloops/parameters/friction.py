r"""Joint friction of the manipulators, for the ``friction`` scenario (plant only: the controllers'
models have none). One entry per system, at the documented level (scale 1); a sweep scales it
(``--range friction=0:2``).

**Panda**: the friction Gaz et al. identified, a sigmoid per joint (C. Gaz, M. Cognetti, A. Oliva,
P. Robuffo Giordano, A. De Luca, "Dynamic Identification of the Franka Emika Panda Robot With
Retrieval of Feasible Parameters Using Penalty-Based Optimization", IEEE RA-L 4(4):4147-4154,
2019, doi:10.1109/LRA.2019.2931248; repository marcocognetti/FrankaEmikaPandaDynModel):

.. math::

    \tau_{f,i}(\dot q_i) = \frac{\varphi_{1,i}}{1 + e^{-\varphi_{2,i} (\dot q_i + \varphi_{3,i})}}
                          - \frac{\varphi_{1,i}}{1 + e^{-\varphi_{2,i} \varphi_{3,i}}}

(:math:`\tau_f(0) = 0`; it levels off at 0.12-0.70 N m by 0.5-1 rad/s). It is the *residual*
friction a torque-controlled Panda shows at its link-side torque sensors, one to two orders
below the friction of arms without them.

**UR5, planar arm, elastic arms**: no identified values are public for the UR5 (the
identification papers publish no tables). Coulomb friction with stiction (MuJoCo's
``frictionloss``) plus viscous friction (``damping``) at one stated rule: Coulomb 2 % of each
joint's torque limit, viscous 0.2 % of it per rad/s. The 2 % is the Panda's, rounded up: Gaz
et al.'s :math:`\varphi_1` over Franka's torque limits is 0.63-7.0 % (0.63-1.5 % on joints 1-4,
2.5-7.0 % on the wrist), median 1.5 %, and that is the residual friction of an arm with link-side
torque sensing (arms without it show more). Limits: the UR5's published ones (150, 28 N m); the
planar and elastic arms' actuator limits of :mod:`flatloops.parameters.actuators`. The elastic
arms' friction is on the motor side (the rotors), where the gearbox is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flatloops.errors import InvalidParameter


def _check_scale(scale: float) -> float:
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale >= 0):
        raise InvalidParameter(f"friction scale {scale!r} is not allowed: it must be a finite number >= 0 "
                               "(1: the documented level)")
    return float(scale)


@dataclass(frozen=True)
class SigmoidFriction:
    """Gaz et al.'s friction model, one entry per joint (module docstring).

    Attributes:
        phi1: the level [N m].
        phi2: the steepness [s/rad].
        phi3: the velocity offset [rad/s].
    """

    phi1: tuple[float, ...]
    phi2: tuple[float, ...]
    phi3: tuple[float, ...]

    def __len__(self) -> int:
        """The number of joints."""
        return len(self.phi1)

    def scaled(self, scale: float) -> SigmoidFriction:
        """The same curves with their levels (phi1) times ``scale``."""
        s = _check_scale(scale)
        return SigmoidFriction(tuple(s * p for p in self.phi1), self.phi2, self.phi3)

    def offsets(self) -> tuple[float, ...]:
        """:math:`\\varphi_1 / (1 + e^{-\\varphi_2 \\varphi_3})` per joint [N m] (makes tau_f(0) = 0)."""
        return tuple(p1 / (1.0 + math.exp(-p2 * p3)) for p1, p2, p3 in zip(self.phi1, self.phi2, self.phi3,
                                                                           strict=True))

    def torque(self, qd) -> list[float]:
        """:math:`\\tau_f(\\dot q)` [N m] at joint velocities ``qd`` [rad/s] (the torque friction
        takes; the joint feels :math:`-\\tau_f`): the C callback's arithmetic, operation for operation."""
        terms = zip(qd, self.phi1, self.phi2, self.phi3, self.offsets(), strict=True)
        return [p1 / (1.0 + math.exp(-p2 * (float(v) + p3))) - off for v, p1, p2, p3, off in terms]


@dataclass(frozen=True)
class DryFriction:
    """Coulomb friction with stiction (MuJoCo ``frictionloss``) and viscous friction (``damping``),
    one entry per joint.

    Attributes:
        coulomb: the dry friction level [N m].
        viscous: the viscous coefficient [N m s/rad].
    """

    coulomb: tuple[float, ...]
    viscous: tuple[float, ...]

    def __len__(self) -> int:
        """The number of joints."""
        return len(self.coulomb)

    def scaled(self, scale: float) -> DryFriction:
        s = _check_scale(scale)
        return DryFriction(tuple(s * c for c in self.coulomb), tuple(s * v for v in self.viscous))

    @classmethod
    def of_limits(cls, limits) -> DryFriction:
        """The stated rule: Coulomb 2 % of each torque limit [N m], viscous 0.2 % of it per rad/s."""
        return cls(tuple(0.02 * float(x) for x in limits), tuple(0.002 * float(x) for x in limits))


JointFriction = SigmoidFriction | DryFriction

#: Gaz et al. 2019, Table / ``get_FrictionTorque.m`` (joints 1-7)
PANDA_GAZ = SigmoidFriction(
    phi1=(0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489),
    phi2=(5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336),
    phi3=(0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526),
)

#: the UR5's published torque limits [N m] (ur_description ``joint_limits.yaml``)
UR5_TORQUE_LIMITS = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
