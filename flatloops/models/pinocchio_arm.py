r"""A fully actuated serial manipulator as the controller sees it, from Pinocchio.

Paper Eq. 36-37 with :math:`x_{13} = q`, :math:`x_{46} = \dot q`:

.. math::

    f(x) = -M(q)^{-1} \big(C(q, \dot q) + G(q)\big), \qquad g(x) = M(q)^{-1},

:math:`M^{-1}` from ``pinocchio.computeMinverse`` and :math:`C + G` from
``pinocchio.nonLinearEffects`` (for the planar arm :math:`G = 0`; for UR5 and Panda gravity
acts). :math:`u = g^{-1}(a - f)` equals :math:`M a + C + G`, which ``pinocchio.rnea`` returns
in one pass: :meth:`PinocchioArm.input_for` uses it, and a test holds it to the literal
:math:`g^{-1}(a - f)` to round-off.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np
import pinocchio as pin

from flatloops.method.columns import per_copy
from flatloops.method.kinematics import Identity
from flatloops.models import pinocchio_source
from flatloops.models.base import TriangularModel


class PinocchioArm(TriangularModel):
    """Pinocchio model of a manipulator built from an MJCF file or URDF text.

    Args:
        mjcf: path of the MJCF file (the same file the MuJoCo plant loads).
        urdf: URDF text instead (the same text the MuJoCo plant compiles).
        gravity: False drops G from the model (for the test that shows gravity matters).
    """

    input_method = "Pinocchio RNEA, M a + C + G"
    columns = True  # input_for per column, the rest elementwise

    def __init__(self, mjcf: str | Path | None = None, urdf: str | None = None, gravity: bool = True):
        if (mjcf is None) == (urdf is None):
            raise ValueError("give exactly one of mjcf and urdf")
        self.source = (None if mjcf is None else str(mjcf), urdf, gravity)
        if mjcf is not None:  # parsed once per file, copied (flatloops.models.pinocchio_source)
            self.pin_model = pinocchio_source.model_from_mjcf(mjcf)
        else:
            self.pin_model = pinocchio_source.model_from_urdf(urdf)
        if not gravity:
            self.pin_model.gravity.linear[:] = 0.0
        self.pin_data = self.pin_model.createData()
        self._model_pool = None
        self.n = self.pin_model.nv
        self.stage1 = Identity(self.n)

    def rows_loops(self, x13, x46, p, v, a, gains):
        """The two-stage successive loops of many copies given as rows (copies, n): ``(u,
        x46*, V)`` (rows, rows, one V per copy), each value bitwise what
        :func:`~flatloops.method.loops.successive_loops` gives for the same copies as columns
        (the same IEEE operations on the same numbers; stage 1 is the identity), in a dozen
        array operations. ``gains``: :math:`K_1` of the value and of the rate, :math:`K_2`, as
        rows. None where a subclass redefines a stage (its loops are its own)."""
        if not self._stages_as_defined():
            return None
        k1, k1_rate, k2 = gains
        z1 = x13 - p  # stage 1: z = states[0] - alpha[:2]; rate = alpha[1:3] - K1 z
        star = v - k1 * z1
        star_dot = a - k1_rate * (x46 - v)
        z2 = x46 - star  # stage 2: z = x46 - x46*; rate = x46*' - K2 z; u = RNEA(rate)
        rate = star_dot - k2 * z2
        copies, n = x13.shape
        u = pin.rneaInParallel(1, self._pool(), x13.T, x46.T, rate.T).reshape(n, copies).T
        return u, star, 0.5 * (np.vecdot(z1, z1) + np.vecdot(z2, z2))

    def _stages_as_defined(self) -> bool:
        """Whether the stages are this class's own (a subclass that redefines one, or its
        stage 1, is not given the rows form; one that redefines ``input_for`` is not either,
        since the rows form calls Pinocchio's RNEA itself)."""
        cls = type(self)
        return (isinstance(self.stage1, Identity) and cls.stage_states is TriangularModel.stage_states
                and cls.stage_inverse is TriangularModel.stage_inverse
                and cls.coupling_transpose is TriangularModel.coupling_transpose
                and cls.input_for is PinocchioArm.input_for)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """:math:`M(q)` [kg m^2], symmetric."""
        m = pin.crba(self.pin_model, self.pin_data, q)
        return np.triu(m) + np.triu(m, 1).T

    def mass_matrix_inverse(self, q: np.ndarray) -> np.ndarray:
        """:math:`M(q)^{-1}`; for columns q (n, copies), one per copy, (copies, n, n)."""
        if q.ndim == 2:
            model, data = self.pin_model, self.pin_data
            return np.array([pin.computeMinverse(model, data, c) for c in np.ascontiguousarray(q.T)])
        return pin.computeMinverse(self.pin_model, self.pin_data, q).copy()

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """:math:`C(q, \\dot q) + G(q)` [N m]."""
        return pin.nonLinearEffects(self.pin_model, self.pin_data, q, dq).copy()

    def drift(self, x13, x46):
        return -self.mass_matrix_inverse(x13) @ self.bias(x13, x46)

    def input_gain(self, x13, x46):
        return self.mass_matrix_inverse(x13)

    def last_rate(self, x13, x46, u):
        """:math:`\\ddot q = M^{-1}(u - C\\dot q - G)` (``pinocchio.aba``; per copy for columns)."""
        if x13.ndim == 2:
            return per_copy(partial(pin.aba, self.pin_model, self.pin_data), x13, x46, u)
        return pin.aba(self.pin_model, self.pin_data, x13, x46, u).copy()

    def forward_dynamics_columns(self, x13, x46, u):
        r""":math:`\ddot q = M^{-1}(u - C\dot q - G)` for columns (n, copies) in one call,
        ``pinocchio.abaInParallel`` on one thread: each column the same whatever the others (not
        bitwise :meth:`last_rate`'s ``pinocchio.aba``, within 1e-11: for callers that use it in
        single runs and batches alike, as the estimators do)."""
        return pin.abaInParallel(1, self._pool(), np.asfortranarray(x13), np.asfortranarray(x46),
                                 np.asfortranarray(u)).reshape(x13.shape)

    def same_as(self, other) -> bool:
        return type(other) is type(self) and other.source == self.source

    def input_for(self, x13, x46, x46_dot):
        """:math:`u = M\\dot x_{46} + C + G` [N m] (``pinocchio.rnea``); for columns (n, copies)
        ``pinocchio.rneaInParallel`` on one thread, the same RNEA per copy in C++ (bitwise equal,
        tested) without a Python call per copy."""
        if x13.ndim == 2:  # (one copy: Pinocchio gives a vector; its column)
            return pin.rneaInParallel(1, self._pool(), np.asfortranarray(x13), np.asfortranarray(x46),
                                      np.asfortranarray(x46_dot)).reshape(x13.shape)
        return pin.rnea(self.pin_model, self.pin_data, x13, x46, x46_dot).copy()

    def _pool(self):
        """The ``pinocchio.ModelPool`` of the columns path, made on first use: a copy of
        ``pin_model`` as it is then (the model is not meant to change after construction)."""
        if self._model_pool is None:
            self._model_pool = pin.ModelPool(self.pin_model, 1)
        return self._model_pool
