r"""The inverse dynamics :math:`\tau(t) = \mathrm{RNEA}(q(t), \dot q(t), w(t))` and its first two
time derivatives along a motion, exactly, by a Newton-Euler recursion on second-order jets.

A *jet* of a quantity is the array of its value and its first two time derivatives, shape
``(3, ...)``. Every step of the recursive Newton-Euler algorithm (Featherstone, *Rigid Body
Dynamics Algorithms*, Table 5.1; Pinocchio's convention: motions ``[v; omega]``, forces
``[f; n]``, base acceleration ``-gravity``) is a sum of products, so carrying jets through it with
the Leibniz rule

.. math:: (ab)' = a'b + ab', \qquad (ab)'' = a''b + 2a'b' + ab''

gives :math:`\tau, \dot\tau, \ddot\tau` exactly (no differencing). Pinocchio's Python bindings
(pin 4.1) have first-order RNEA derivatives but no second-order ones; the elastic-joint
controller needs :math:`\ddot\tau`. The value is held to ``pinocchio.rnea`` and the first
derivative to ``computeRNEADerivatives`` by the tests, the second to a finite difference.

Supported: serial chains of revolute joints (Pinocchio's RX, RY, RZ and unaligned revolute
joints), each joint's parent the previous one.

:class:`RneaJets` is the NumPy implementation and the reference; :class:`CompiledRneaJets` runs
the same recursion in C (``flatloops/native/rnea_jets.c``, about 70x faster) and is held to it to
round-off by the tests. :func:`rnea_jets` gives the compiled one where it can be built, else
(announced once) the NumPy one.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pinocchio as pin

from flatloops import native
from flatloops.errors import InvalidParameter

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class RneaJets:
    """Jets of RNEA for a Pinocchio model of a revolute chain.

    Args:
        model: a ``pinocchio.Model`` whose joints are revolute, each the child of the previous.
    """

    def __init__(self, model: pin.Model):
        self.n = model.nv
        self.axes, self.rotations, self.translations, self.inertias = [], [], [], []
        self.bodies = []  # (mass [kg], centre of mass [m], inertia about it [kg m^2]) per body
        for i in range(1, model.njoints):
            joint = model.joints[i]
            name = joint.shortname()
            if name in _AXES:
                axis = np.array(_AXES[name])
            elif name == "JointModelRevoluteUnaligned":
                axis = np.array(joint.extract().axis, float)
            else:
                raise InvalidParameter(
                    f"joint {model.names[i]!r} is a {name}; RneaJets needs revolute joints")
            if model.parents[i] != i - 1:
                raise InvalidParameter(f"joint {model.names[i]!r} is not the child of the previous one")
            placement = model.jointPlacements[i]
            inertia = model.inertias[i]
            m, c, ic = inertia.mass, np.array(inertia.lever), np.array(inertia.inertia)
            spatial = np.zeros((6, 6))  # about the body origin, [v; omega] -> [f; n]
            spatial[:3, :3] = m * np.eye(3)
            spatial[:3, 3:] = -m * _skew(c)
            spatial[3:, :3] = m * _skew(c)
            spatial[3:, 3:] = ic - m * _skew(c) @ _skew(c)
            self.axes.append(axis)
            self.rotations.append(np.array(placement.rotation))
            self.translations.append(np.array(placement.translation))
            self.inertias.append(spatial)
            self.bodies.append((m, c, ic))
        self.gravity = np.array(model.gravity.linear)
        eye = np.eye(3)  # the same constant matrix on each order of a jet
        self._k = [_skew(a) for a in self.axes]
        self._kk = [k @ k for k in self._k]
        self._cross_p = [np.kron(eye, _skew(p)) for p in self.translations]
        self._blocks = [tuple(np.kron(eye, b) for b in (s[:3, :3], s[:3, 3:], s[3:, :3], s[3:, 3:]))
                        for s in self.inertias]

    def torque(self, q: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Jets of tau, shape (3, n), from the jets ``q`` (q, q', q''), ``v`` (q', q'', q''') and
        ``w`` (w, w', w''), each of shape (3, n) [rad, rad/s, ...; gives N m, N m/s, N m/s^2].

        A vector's jet is flattened to 9 numbers (value, first, second derivative), and a
        product with a matrix's jet is one product with its 9 x 9 block Toeplitz form
        ``[[A, 0, 0], [A', A, 0], [A'', 2A', A]]`` (the Leibniz rule)."""
        q, v, w = np.asarray(q, float), np.asarray(v, float), np.asarray(w, float)
        lin = np.zeros(9)  # jets of the parent's spatial velocity [v; omega], in its frame
        ang = np.zeros(9)
        alin = np.zeros(9)
        alin[:3] = -self.gravity  # the base accelerates at -g: gravity as a fictitious acceleration
        aang = np.zeros(9)
        frames, forces = [], []
        for i in range(self.n):
            axis, k = self.axes[i], self._k[i]
            qi = q[:, i]
            r0 = self.rotations[i] @ _rotation(axis, qi[0])  # parent -> child rotation and its jet
            r1 = r0 @ k * qi[1]
            r2 = r0 @ (self._kk[i] * qi[1] ** 2 + k * qi[2])
            t_r = _toeplitz(r0, r1, r2)
            t_rt = _toeplitz(r0.T, r1.T, r2.T)
            cross_p = self._cross_p[i]
            spin = np.outer(v[:, i], axis).ravel()  # jet of S q'_i (angular)
            # the parent's motion seen in this body (actInv), plus the joint's
            lin, ang, alin, aang = (t_rt @ (lin - cross_p @ ang), t_rt @ ang + spin,
                                    t_rt @ (alin - cross_p @ aang), t_rt @ aang)
            # a_i = X a_parent + S w_i + v_i x (S q'_i)
            s_ang, s_lin = _toeplitz_skew(ang), _toeplitz_skew(lin)
            aang = aang + np.outer(w[:, i], axis).ravel() + s_ang @ spin
            alin = alin + s_lin @ spin
            # f_i = I a_i + v_i x* (I v_i)
            iff, ifn, inf, inn = self._blocks[i]
            pf, pn = iff @ lin + ifn @ ang, inf @ lin + inn @ ang  # momentum [linear; angular]
            force = iff @ alin + ifn @ aang + s_ang @ pf
            torque = inf @ alin + inn @ aang + s_ang @ pn + s_lin @ pf
            frames.append((t_r, cross_p))
            forces.append([force, torque])
        tau = np.zeros((3, self.n))
        for i in reversed(range(self.n)):
            force, torque = forces[i]
            tau[:, i] = torque.reshape(3, 3) @ self.axes[i]
            if i > 0:  # the parent carries this body's force (act: R f, R n + p x R f)
                t_r, cross_p = frames[i]
                rf = t_r @ force
                forces[i - 1][0] = forces[i - 1][0] + rf
                forces[i - 1][1] = forces[i - 1][1] + t_r @ torque + cross_p @ rf
        return tau


class CompiledRneaJets:
    """:class:`RneaJets` in C: the same arguments and results, to round-off.

    Args:
        model: as for :class:`RneaJets`.
        library: the loaded kernel (``flatloops.native.load("rnea_jets")``).
    """

    def __init__(self, model: pin.Model, library: ctypes.CDLL):
        reference = RneaJets(model)  # checks the joints and reads the parameters
        self.n = reference.n
        rows = [np.concatenate([axis, rotation.ravel(), translation, [m], c, ic.ravel()])
                for axis, rotation, translation, (m, c, ic) in zip(
                    reference.axes, reference.rotations, reference.translations, reference.bodies,
                    strict=True)]
        self._model = np.ascontiguousarray(np.concatenate([*rows, reference.gravity]))
        self._jets = np.zeros((3, 3, self.n))  # the jets of q, q', w: one buffer, fixed addresses
        self._out = np.zeros((3, self.n))
        self._call = library.rnea_jets
        self._call.restype = ctypes.c_int
        self._call.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 5
        base, size = self._jets.ctypes.data, self._jets[0].nbytes
        self._args = (self.n, self._model.ctypes.data, base, base + size, base + 2 * size,
                      self._out.ctypes.data)

    def torque(self, q, v, w) -> np.ndarray:
        """As :meth:`RneaJets.torque` (each argument shaped (3, n), or a list of 3 arrays)."""
        jets = self._jets
        jets[0], jets[1], jets[2] = q, v, w
        self._call(*self._args)
        return self._out.copy()


def rnea_jets(model: pin.Model) -> RneaJets | CompiledRneaJets:
    """The compiled jets of ``model`` where the C kernel can be had, else (announced once on
    standard error) the NumPy ones."""
    library = native.load("rnea_jets")
    return RneaJets(model) if library is None else CompiledRneaJets(model, library)


def _toeplitz(a0: np.ndarray, a1: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """The 9 x 9 block Toeplitz form of a 3 x 3 matrix's jet."""
    out = np.zeros((9, 9))
    out[0:3, 0:3] = out[3:6, 3:6] = out[6:9, 6:9] = a0
    out[3:6, 0:3] = out[6:9, 3:6] = a1
    out[6:9, 3:6] *= 2.0
    out[6:9, 0:3] = a2
    return out


def _toeplitz_skew(x: np.ndarray) -> np.ndarray:
    """The Toeplitz form of the jet of skew(x), x a flattened vector jet (9,): its product with
    a jet b is the jet of x cross b."""
    return _toeplitz(_skew(x[0:3]), _skew(x[3:6]), _skew(x[6:9]))


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about the unit ``axis`` (Rodrigues)."""
    k = _skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)
