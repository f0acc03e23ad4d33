r"""Six-degree-of-freedom kinematics in Euler angles (Fossen's zyx convention, NED world, FRD body).

.. math::

    \dot\eta = J(\eta)\,\nu, \qquad J = \begin{pmatrix} R(\Theta) & 0 \\ 0 & T(\Theta) \end{pmatrix},
    \qquad \eta = (x, y, z, \phi, \theta, \psi), \quad \nu = (u, v, w, p, q, r)

with :math:`R = R_z(\psi) R_y(\theta) R_x(\phi)` the body-to-world rotation and
:math:`T` the map from body rates to Euler-angle rates,

.. math::

    T = \begin{pmatrix} 1 & s_\phi t_\theta & c_\phi t_\theta \\ 0 & c_\phi & -s_\phi \\
        0 & s_\phi / c_\theta & c_\phi / c_\theta \end{pmatrix}, \qquad
    T^{-1} = \begin{pmatrix} 1 & 0 & -s_\theta \\ 0 & c_\phi & s_\phi c_\theta \\
        0 & -s_\phi & c_\phi c_\theta \end{pmatrix}.

The attitude decision. The plant integrates a quaternion (MuJoCo's free joint: no singularity);
the laws are written in Euler angles, whose :math:`T` is singular at :math:`\theta = \pm 90°`.
The references keep :math:`|\theta| \le` :data:`PITCH_LIMIT` and a reference that would come
nearer is refused before the run (:func:`check_attitude`). The heading the plant measures is in
:math:`(-\pi, \pi]`; the references keep :math:`|\psi| \le` :data:`HEADING_LIMIT`, so that a
tracking error never wraps.
"""

from __future__ import annotations

import math

import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.kinematics import Stage1Map

PITCH_LIMIT = math.radians(75.0)  #: the largest |pitch| of a reference [rad] (T is singular at 90 deg)
HEADING_LIMIT = math.pi - 0.5  #: the largest |heading| of a reference [rad] (no wrap near +-pi)


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """:math:`R = R_z(\\psi) R_y(\\theta) R_x(\\phi)`, body to world (3 x 3)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ])


def rate_map(phi: float, theta: float) -> np.ndarray:
    """:math:`T(\\Theta)`: Euler-angle rates from body rates (3 x 3)."""
    cf, sf, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def rate_map_inverse(phi: float, theta: float) -> np.ndarray:
    """:math:`T^{-1}(\\Theta)`: body rates from Euler-angle rates (3 x 3)."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])


def euler_from_quaternion(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """(phi, theta, psi) [rad] of the unit quaternion (w, x, y, z), psi in (-pi, pi]."""
    phi = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    theta = math.asin(min(1.0, max(-1.0, 2 * (qw * qy - qz * qx))))
    psi = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return phi, theta, psi


def quaternion_from_euler(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """The unit quaternion (w, x, y, z) of :func:`rotation`."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (cf * ct * cp + sf * st * sp, sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp, cf * ct * sp - sf * st * cp)


def check_attitude(number: int, t: np.ndarray, p: np.ndarray) -> None:
    """Refuse, before running, reference ``number`` whose pitch comes within 15 deg of +-90 deg
    or whose heading leaves +-(pi - 0.5) rad (samples ``p`` of (x, y, z, phi, theta, psi) at
    times ``t`` [s])."""
    for column, limit, what in ((4, PITCH_LIMIT, "pitch"), (5, HEADING_LIMIT, "heading")):
        outside = np.abs(p[:, column]) > limit
        if outside.any():
            k = int(np.argmax(outside))
            raise InvalidParameter(
                f"trajectory {number} reaches {what} {math.degrees(p[k, column]):.1f} deg "
                f"at t = {t[k]:.3f} s; "
                f"the laws use Euler angles, so a reference must keep |{what}| <= "
                f"{math.degrees(limit):.1f} deg" + (" (T is singular at +-90 deg)" if column == 4 else
                                                    " (the measured heading wraps at +-180 deg)"))


class EulerKinematics(Stage1Map):
    """:math:`\\dot\\eta = J(\\eta) \\nu` (module docstring), with the pull-back
    :math:`\\nu^* = J^{-1} w` and its analytic derivative along :math:`\\dot\\eta = J \\nu`:
    :math:`\\dot{(R^T)} w_l = -\\omega \\times R^T w_l` and
    :math:`\\dot{(T^{-1})} = \\dot\\phi\\, \\partial_\\phi T^{-1}
    + \\dot\\theta\\, \\partial_\\theta T^{-1}`."""

    def rate(self, x13, x46):
        phi, theta, psi = float(x13[3]), float(x13[4]), float(x13[5])
        R, T = rotation(phi, theta, psi), rate_map(phi, theta)
        return np.concatenate([R @ x46[:3], T @ x46[3:]])

    def pull_back(self, x13, x46, w, w_dot):
        phi, theta, psi = float(x13[3]), float(x13[4]), float(x13[5])
        R, T, Ti = rotation(phi, theta, psi), rate_map(phi, theta), rate_map_inverse(phi, theta)
        lin = R.T @ w[:3]
        ang = Ti @ w[3:]
        phi_dot, theta_dot, _ = (T @ x46[3:]).tolist()
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        w1, w2 = float(w[4]), float(w[5])  # d/dt T^-1 acts on the q, r rows' columns 2 and 3 only
        ti_dot_w = (-ct * theta_dot * w2,
                    -sf * phi_dot * w1 + (cf * ct * phi_dot - sf * st * theta_dot) * w2,
                    -cf * phi_dot * w1 + (-sf * ct * phi_dot - cf * st * theta_dot) * w2)
        p, q, r = x46[3:].tolist()
        a, b, c = lin.tolist()
        omega_x_lin = (q * c - r * b, r * a - p * c, p * b - q * a)
        lin_dot = R.T @ w_dot[:3] - omega_x_lin
        ang_dot = Ti @ w_dot[3:] + ti_dot_w
        return np.concatenate([lin, ang]), np.concatenate([lin_dot, ang_dot])

    def transpose(self, x13, z):
        """:math:`J^T z` (backstepping's cross term)."""
        phi, theta, psi = float(x13[3]), float(x13[4]), float(x13[5])
        return np.concatenate([rotation(phi, theta, psi).T @ z[:3], rate_map(phi, theta).T @ z[3:]])

    def matrix(self, x13):
        phi, theta, psi = float(x13[3]), float(x13[4]), float(x13[5])
        J = np.zeros((6, 6))
        J[:3, :3], J[3:, 3:] = rotation(phi, theta, psi), rate_map(phi, theta)
        return J
