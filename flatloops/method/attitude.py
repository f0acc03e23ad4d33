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
from flatloops.method.columns import cos_sin
from flatloops.method.kinematics import Stage1Map

PITCH_LIMIT = math.radians(75.0)  #: the largest ``|pitch|`` of a reference [rad] (T is singular at 90 deg)
HEADING_LIMIT = math.pi - 0.5  #: the largest ``|heading|`` of a reference [rad] (no wrap near +-pi)


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """:math:`R = R_z(\\psi) R_y(\\theta) R_x(\\phi)`, body to world (3 x 3)."""
    return np.array(rotation_entries(phi, theta, psi)[0])


def rate_map(phi: float, theta: float) -> np.ndarray:
    """:math:`T(\\Theta)`: Euler-angle rates from body rates (3 x 3)."""
    cf, sf, ct, tt = math.cos(phi), math.sin(phi), math.cos(theta), math.tan(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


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


def rotation_entries(phi, theta, psi):
    """The entries of R (row by row) and the sines and cosines ``(R, cf, sf, ct, st)``,
    elementwise: numbers for one run (``math``'s), arrays of one entry per copy for columns
    (:mod:`flatloops.method.columns`)."""
    cf, sf = cos_sin(phi)
    ct, st = cos_sin(theta)
    cp, sp = cos_sin(psi)
    R = ((cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st),
         (sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf),
         (-st, ct * sf, ct * cf))
    return R, cf, sf, ct, st


class EulerKinematics(Stage1Map):
    """:math:`\\dot\\eta = J(\\eta) \\nu` (module docstring), with the pull-back
    :math:`\\nu^* = J^{-1} w` and its analytic derivative along :math:`\\dot\\eta = J \\nu`:
    :math:`\\dot{(R^T)} w_l = -\\omega \\times R^T w_l` and
    :math:`\\dot{(T^{-1})} = \\dot\\phi\\, \\partial_\\phi T^{-1}
    + \\dot\\theta\\, \\partial_\\theta T^{-1}`.

    Written entry by entry (no matrix products), so that it takes one run's vectors (6,) or
    columns (6, copies) with the same bits per copy."""

    def rate(self, x13, x46):
        R, cf, sf, ct, st = rotation_entries(x13[3], x13[4], x13[5])
        u, v, w, p, q, r = x46
        tt = st / ct
        return np.array([
            R[0][0] * u + R[0][1] * v + R[0][2] * w,
            R[1][0] * u + R[1][1] * v + R[1][2] * w,
            R[2][0] * u + R[2][1] * v + R[2][2] * w,
            p + sf * tt * q + cf * tt * r,
            cf * q - sf * r,
            sf / ct * q + cf / ct * r,
        ])

    def pull_back(self, x13, x46, w, w_dot):
        R, cf, sf, ct, st = rotation_entries(x13[3], x13[4], x13[5])
        p, q, r = x46[3], x46[4], x46[5]
        w0, w1, w2, w3, w4, w5 = w
        d0, d1, d2, d3, d4, d5 = w_dot
        # R^T w (linear), T^-1 w (angular)
        a = R[0][0] * w0 + R[1][0] * w1 + R[2][0] * w2
        b = R[0][1] * w0 + R[1][1] * w1 + R[2][1] * w2
        c = R[0][2] * w0 + R[1][2] * w1 + R[2][2] * w2
        tt = st / ct
        phi_dot = p + sf * tt * q + cf * tt * r  # the Euler rates along the flow
        theta_dot = cf * q - sf * r
        star = np.array([a, b, c, w3 - st * w5, cf * w4 + sf * ct * w5, -sf * w4 + cf * ct * w5])
        # d/dt R^T w_l = R^T w_l' - omega x R^T w_l; d/dt T^-1 w_a = T^-1 w_a' + (T^-1)' w_a
        star_dot = np.array([
            R[0][0] * d0 + R[1][0] * d1 + R[2][0] * d2 - (q * c - r * b),
            R[0][1] * d0 + R[1][1] * d1 + R[2][1] * d2 - (r * a - p * c),
            R[0][2] * d0 + R[1][2] * d1 + R[2][2] * d2 - (p * b - q * a),
            d3 - st * d5 - ct * theta_dot * w5,
            cf * d4 + sf * ct * d5 - sf * phi_dot * w4 + (cf * ct * phi_dot - sf * st * theta_dot) * w5,
            -sf * d4 + cf * ct * d5 - cf * phi_dot * w4 + (-sf * ct * phi_dot - cf * st * theta_dot) * w5,
        ])
        return star, star_dot

    def transpose(self, x13, z):
        """:math:`J^T z` (backstepping's cross term)."""
        R, cf, sf, ct, st = rotation_entries(x13[3], x13[4], x13[5])
        z0, z1, z2, z3, z4, z5 = z
        tt = st / ct
        return np.array([
            R[0][0] * z0 + R[1][0] * z1 + R[2][0] * z2,
            R[0][1] * z0 + R[1][1] * z1 + R[2][1] * z2,
            R[0][2] * z0 + R[1][2] * z1 + R[2][2] * z2,
            z3,
            sf * tt * z3 + cf * z4 + sf / ct * z5,
            cf * tt * z3 - sf * z4 + cf / ct * z5,
        ])

    def matrix(self, x13):
        phi, theta, psi = float(x13[3]), float(x13[4]), float(x13[5])
        J = np.zeros((6, 6))
        J[:3, :3], J[3:, 3:] = rotation(phi, theta, psi), rate_map(phi, theta)
        return J
