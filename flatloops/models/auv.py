r"""The AUV as the controller sees it: paper Eq. 49-52 with the typos corrected.

.. math::

    \dot x_{13} = R_{13}(\psi)\, x_{46}, \qquad \dot x_{46} = f_{46}(x) + g_{46}\, u

    f_{46} = \begin{pmatrix}
        (M_v v r - X_u u - D_u u|u|) / M_u \\
        (-M_u u r - Y_v v - D_v v|v|) / M_v \\
        ((M_u - M_v) u v - N_r r - D_r r|r|) / M_r
    \end{pmatrix}, \qquad g_{46} = \mathrm{diag}(1/M_u, 1/M_v, 1/M_r)

(Eq. 48-49 write :math:`D_u x_6|x_6|` for :math:`D_u x_4|x_4|` and "u r" for :math:`x_4 x_6`.)
Built from its own :class:`~flatloops.parameters.auv.AUVParameters`, never from the plant.
"""

from __future__ import annotations

import numpy as np

from flatloops.method.kinematics import PlanarYaw
from flatloops.models.base import TriangularModel
from flatloops.models.compiled_columns import KernelModel, KernelStage1
from flatloops.parameters.auv import BLUEROV2_HEAVY, AUVParameters


class AUVModel(KernelModel, TriangularModel):
    """Controller-side AUV model with parameters ``params`` (default: BlueROV2 Heavy)."""

    n = 3
    kernel = "auv_columns"  #: its columns arithmetic in C (flatloops.models.compiled_columns)
    input_method = "closed form of Eq. 57"
    columns = True  # closed forms, elementwise

    def same_as(self, other) -> bool:
        return type(other) is type(self) and other.params == self.params

    def __init__(self, params: AUVParameters = BLUEROV2_HEAVY):
        self.params = params
        self._compiled = self.lazy_kernel()  # the C columns kernel (KernelModel), made on first use
        self.stage1 = _PlanarYawColumns(self._kernel)

    def fused_loops(self, x13, x46, reference, gains, backstepping=False, disturbance=None):
        """The two-stage successive loops of columns in one compiled call (see
        :meth:`TriangularModel.fused_loops <flatloops.models.base.TriangularModel.fused_loops>`),
        or None without the kernel or for gains not stacked as jets of columns."""
        kernel = self._kernel() if np.ndim(x46) == 2 else None
        m = np.shape(x46)[-1]
        if (kernel is None or np.shape(reference) != (3, 3, m) or np.shape(gains[0]) != (2, 3, m)
                or np.shape(gains[1]) != (1, 3, m)):
            return None
        return kernel.loops(x13, x46, reference, gains[0], gains[1][0], disturbance, backstepping)

    def fused_law(self, law, x13, x46, reference, constants):
        """``ctc``'s or ``smc``'s step on columns in one compiled call (see
        :meth:`TriangularModel.fused_law <flatloops.models.base.TriangularModel.fused_law>`), or
        None without the kernel or for constants not stacked per copy."""
        kernel = self._kernel() if np.ndim(x46) == 2 else None
        m = np.shape(x46)[-1]
        shapes = None if kernel is None else kernel.constant_shapes(law, m)
        if (shapes is None or len(reference) != 3
                or any(np.shape(f) != (3, m) for f in reference)
                or tuple(np.shape(c) for c in constants) != shapes):
            return None
        return kernel.law(law, x13, x46, reference, constants)

    def drift(self, x13, x46):
        if np.ndim(x46) == 2 and self._kernel() is not None:
            return self._kernel().drift(x46)
        p = self.params
        u, v, r = x46
        return np.array([
            (p.Mv * v * r - p.Xu * u - p.Du * u * abs(u)) / p.Mu,
            (-p.Mu * u * r - p.Yv * v - p.Dv * v * abs(v)) / p.Mv,
            ((p.Mu - p.Mv) * u * v - p.Nr * r - p.Dr * r * abs(r)) / p.Mr,
        ])

    def input_gain(self, x13, x46):
        p = self.params
        return np.diag([1.0 / p.Mu, 1.0 / p.Mv, 1.0 / p.Mr])

    def input_for(self, x13, x46, x46_dot):
        """:math:`g^{-1}(a - f)` in closed form (g is diagonal)."""
        if np.ndim(x46) == 2 and self._kernel() is not None:
            return self._kernel().input_for(x46, x46_dot)
        p = self.params
        u, v, r = x46
        a = x46_dot
        return np.array([
            p.Mu * a[0] - p.Mv * v * r + p.Xu * u + p.Du * u * abs(u),
            p.Mv * a[1] + p.Mu * u * r + p.Yv * v + p.Dv * v * abs(v),
            p.Mr * a[2] - (p.Mu - p.Mv) * u * v + p.Nr * r + p.Dr * r * abs(r),
        ])


class _PlanarYawColumns(KernelStage1, PlanarYaw):
    """:class:`~flatloops.method.kinematics.PlanarYaw` whose columns go to the compiled kernel."""
