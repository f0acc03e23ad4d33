r"""Parameters of the horizontal-plane AUV model (paper Eq. 47, typos corrected):

.. math::

    M_u \dot u &= M_v v r - X_u u - D_u u|u| + F_u \\
    M_v \dot v &= -M_u u r - Y_v v - D_v v|v| + F_v \\
    M_r \dot r &= (M_u - M_v) u v - N_r r - D_r r|r| + F_r

:math:`M_u, M_v, M_r` include the added mass, so :math:`M_u \ne M_v` in general and the Munk
moment :math:`(M_u - M_v) u v` is not zero. The same dataclass parameterises the MuJoCo plant's
hydrodynamics and the controller's model, separately, so that the two can differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from flatloops.errors import InvalidParameter

_UNITS = {
    "Mu": "kg", "Mv": "kg", "Mr": "kg m^2",
    "Xu": "kg/s", "Yv": "kg/s", "Nr": "kg m^2/s",
    "Du": "kg/m", "Dv": "kg/m", "Dr": "kg m^2",
}
_INERTIAS = ("Mu", "Mv", "Mr")


@dataclass(frozen=True)
class AUVParameters:
    """Inertia (rigid body + added mass) and damping of Eq. 47; all finite, inertias > 0,
    dampings >= 0.

    Attributes:
        Mu, Mv [kg]: surge and sway inertia, mass plus added mass.
        Mr [kg m^2]: yaw inertia plus added inertia.
        Xu, Yv [kg/s], Nr [kg m^2/s]: linear damping.
        Du, Dv [kg/m], Dr [kg m^2]: quadratic damping.
    """

    Mu: float
    Mv: float
    Mr: float
    Xu: float
    Yv: float
    Nr: float
    Du: float
    Dv: float
    Dr: float

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InvalidParameter(f"{f.name} must be a finite number [{_UNITS[f.name]}], got {value!r}")
            if f.name in _INERTIAS and value <= 0:
                raise InvalidParameter(
                    f"{f.name} must be > 0 [{_UNITS[f.name]}] (an inertia), got {value:g}")
            if f.name not in _INERTIAS and value < 0:
                raise InvalidParameter(
                    f"{f.name} must be >= 0 [{_UNITS[f.name]}] (damping takes energy out), got {value:g}")
            object.__setattr__(self, f.name, float(value))

    def scaled(self, **factors: float) -> AUVParameters:
        """A copy with some parameters multiplied, e.g. ``scaled(Mu=1.2, Dv=0.7)``."""
        return replace(self, **{k: getattr(self, k) * v for k, v in factors.items()})


#: BlueROV2 Heavy, from M. von Benzon et al., "An Open-Source Benchmark Simulator: Control of a
#: BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 10 (2022) 1898: rigid body m = 13.5 kg,
#: I_zz = 0.37 kg m^2; added mass X_u' = 6.3567 kg, Y_v' = 7.1206 kg, N_r' = 0.2215 kg m^2;
#: linear damping X_u = 13.7 kg/s, Y_v = 0, N_r = 0; quadratic damping X_u|u| = 141 kg/m,
#: Y_v|v| = 217 kg/m, N_r|r| = 1.5 kg m^2 (magnitudes; the paper writes them as positive
#: coefficients of a damping matrix, Fossen writes them negative).
BLUEROV2_HEAVY = AUVParameters(
    Mu=13.5 + 6.3567,
    Mv=13.5 + 7.1206,
    Mr=0.37 + 0.2215,
    Xu=13.7,
    Yv=0.0,
    Nr=0.0,
    Du=141.0,
    Dv=217.0,
    Dr=1.5,
)
