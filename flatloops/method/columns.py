r"""Arithmetic that serves one run or many at once, with the same bits per run.

The laws and models are written for one run's vectors, shape (n,). A batch of runs
(:mod:`flatloops.runner.batch`) hands them the same vectors as columns, shape (n, copies): the copies
ride along a trailing axis, so that ``u, v, r = x46`` still unpacks the three components (now
rows of ``copies`` values) and every elementwise operation is the one of the single run, value
for value. Two kinds of operation are not elementwise, and are done here per copy with the very
function a single run calls, so that a batched run is bitwise equal to a single one on any CPU:

- :func:`squared_norm`, :func:`matvec`: :math:`e^T e` and :math:`A x` go to BLAS (``ndarray.dot``
  and ``@``), whose summation order and fused multiply-adds depend on the CPU's kernel; for
  columns they go to the same BLAS kernel once per copy (``np.vecdot`` and a stacked
  ``np.matmul`` call the very routine ``dot`` and ``@`` do, on contiguous vectors);
- :func:`cos_sin`: ``math.cos``/``math.sin`` (the C library's; NumPy's own may differ in the
  last bit on CPUs where it vectorises them).
"""

from __future__ import annotations

import math

import numpy as np


def squared_norm(e: np.ndarray):
    """:math:`e^T e` for a vector (a float), or per column of an (n, copies) array (an array of
    ``copies`` values), each with the BLAS ``dot`` of ``ndarray.dot`` on a contiguous vector."""
    if e.ndim == 1:
        return e.dot(e)
    rows = np.ascontiguousarray(e.T)
    return np.vecdot(rows, rows)


def cos_sin(angle):
    """``(math.cos(angle), math.sin(angle))`` for a number, or per entry of a 1-D array."""
    if not isinstance(angle, np.ndarray) or angle.ndim == 0:
        return math.cos(angle), math.sin(angle)
    count, values = len(angle), angle.tolist()  # Python floats: math's fastest argument
    return (np.fromiter(map(math.cos, values), float, count),
            np.fromiter(map(math.sin, values), float, count))


#: the axes of an array of each rank with the last (the copies) moved first: np.moveaxis(c, -1, 0)
#: without its argument checks, which cost more than the copy on the arrays of one instant
_LAST_FIRST = {rank: (rank - 1, *range(rank - 1)) for rank in range(1, 8)}
_FIRST_LAST = {rank: (*range(1, rank), 0) for rank in range(1, 8)}  #: and back


def per_copy(function, *columns: np.ndarray) -> np.ndarray:
    """``function`` of one copy's arrays, for each copy of arrays whose last axis is the copies
    (each copy's array contiguous, as a single run has it), the results stacked on a last axis:
    for the calls that have no columns form (Pinocchio, the compiled RNEA jets)."""
    rows = [np.ascontiguousarray(c.transpose(_LAST_FIRST[c.ndim])) for c in columns]  # copies first
    stacked = np.array([function(*args) for args in zip(*rows, strict=True)])  # copies first
    return np.ascontiguousarray(stacked.transpose(_FIRST_LAST[stacked.ndim]))  # np.stack(axis=-1)


def matvec(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``a @ x`` for a matrix and a vector, or per copy for matrices (copies, n, n) and columns
    (n, copies), each product the single run's ``@`` on a contiguous vector."""
    if x.ndim == 1:
        return a @ x
    return np.matmul(a, np.ascontiguousarray(x.T)[:, :, None])[:, :, 0].T


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for a matrix and a vector, or per copy for matrices (n, n) or
    (copies, n, n) and columns b (n, copies) (LAPACK's solve per copy, as the single run's)."""
    if b.ndim == 1:
        return np.linalg.solve(a, b)
    return np.linalg.solve(a, np.ascontiguousarray(b.T)[:, :, None])[:, :, 0].T
