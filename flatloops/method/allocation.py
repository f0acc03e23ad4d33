r"""Thrust allocation: the actuator commands :math:`f` that give a generalized force :math:`\tau`.

A vehicle with more thrusters than degrees of freedom has :math:`\tau = B f` with :math:`B`
(n x m, m > n) of full row rank. The laws compute :math:`\tau` and hand it to an allocation:

``pinv`` (the default)
    :math:`f = \mathrm{clip}(B^+ \tau, -f_{max}, f_{max})`: the least-norm thrusts, each clipped
    to its limit. Exact while no thruster saturates; once one does, the clipped thrusts no
    longer give :math:`\tau`, and the other thrusters do not take up what it cannot give.
``qp``
    the bounded least-squares problem
    :math:`\min_f \|B f - \tau\|_W^2 + \epsilon \|f\|^2` subject to :math:`|f_i| \le f_{max,i}`,
    solved with DAQP (a dual active-set QP solver written for exactly such small dense
    problems, in C; <https://github.com/darnstrom/daqp>). :math:`W = \mathrm{diag}(1, 1, 1, w, w,
    w)` with :math:`w = 25` (1 N m of moment weighs as 5 N of force: the moment arms are about
    0.2 m) and :math:`\epsilon = 10^{-6}` makes the solution unique; while no limit is active it is
    the least-norm solution, :math:`B^+\tau`, to about :math:`\epsilon` relative (tested), and under
    saturation it redistributes the thrust, closest to :math:`\tau` in the W norm.
"""

from __future__ import annotations

import copy

import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.method.columns import matvec
from flatloops.registry import Registry

MOMENT_WEIGHT = 25.0  #: w of the QP's weight W on the moment rows [N^2 / (N m)^2]
REGULARISATION = 1e-6  #: epsilon of the QP [1/N^2 relative to W]


class Allocation:
    """The map :math:`\\tau \\mapsto f` of one method (module docstring).

    Args:
        matrix: :math:`B`, shape (n, m) [N or N m per N].
        limits: :math:`f_{max}`, shape (m,) [N] (inf: unlimited).
    """

    name = ""

    def __init__(self, matrix: np.ndarray, limits: np.ndarray):
        self.matrix = np.array(matrix, float)
        self.limits = np.array(np.broadcast_to(np.asarray(limits, float), (self.matrix.shape[1],)))
        self.pseudo_inverse = np.linalg.pinv(self.matrix)

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def columns_of(self, allocations: list[Allocation]) -> Allocation:
        """This allocation for columns (one per copy) whose limits are those of ``allocations``."""
        out = copy.copy(self)
        out.limits = np.stack([a.limits for a in allocations], axis=-1)
        out.copies = list(allocations)
        return out


ALLOCATIONS: Registry[str, type[Allocation]] = Registry("allocation")


@ALLOCATIONS.add("pinv")
class PseudoInverse(Allocation):
    """:math:`f = \\mathrm{clip}(B^+ \\tau)`."""

    name = "pinv"

    def __call__(self, tau):
        limits = self.limits if self.limits.ndim == tau.ndim else self.limits[:, None]  # columns: per copy
        return np.clip(matvec(self.pseudo_inverse, tau), -limits, limits)


@ALLOCATIONS.add("qp")
class BoundedLeastSquares(Allocation):
    """The bounded least squares of the module docstring, with DAQP."""

    name = "qp"

    def __init__(self, matrix, limits):
        super().__init__(matrix, limits)
        try:
            import daqp
        except ImportError as exc:  # a dependency of flatloops: only a broken install lacks it
            raise InvalidParameter("allocation 'qp' needs DAQP: pip install daqp") from exc
        self._solve = daqp.solve
        n, m = self.matrix.shape
        weight = np.ones(n)
        weight[3:] = MOMENT_WEIGHT
        self._weighted = self.matrix.T * weight  # B^T W
        hessian = 2.0 * (self._weighted @ self.matrix + REGULARISATION * np.eye(m))
        self._hessian = np.ascontiguousarray(hessian)
        self._constraints = np.zeros((0, m))
        finite = np.where(np.isfinite(self.limits), self.limits, 1e30)
        self._upper, self._lower = np.ascontiguousarray(finite), np.ascontiguousarray(-finite)
        self._sense = np.zeros(m, dtype=np.int32)
        self.iterations = 0  #: DAQP's iterations in the last solve

    def __call__(self, tau):
        tau = np.asarray(tau, float)
        if tau.ndim == 2:  # columns: one solve per copy, each the single run's, with its limits
            copies = getattr(self, "copies", None) or [self] * tau.shape[1]
            columns = zip(copies, tau.T, strict=True)
            return np.stack([a(np.ascontiguousarray(column)) for a, column in columns], axis=1)
        f = -2.0 * (self._weighted @ tau)
        x, _, status, info = self._solve(self._hessian, np.ascontiguousarray(f), self._constraints,
                                         self._upper, self._lower, self._sense)
        if status < 1:
            raise RuntimeError(f"DAQP failed on the thrust allocation (exit flag {status})")
        self.iterations = int(info["iterations"])
        return np.asarray(x, float)


def make_allocation(method: str, matrix, limits) -> Allocation:
    """The allocation ``method`` (``pinv`` or ``qp``) for :math:`B` = ``matrix`` and ``limits``."""
    return ALLOCATIONS.get(method)(matrix, limits)
