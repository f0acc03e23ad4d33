"""The diagonal gains :math:`K_1, K_2` of the successive loops, validated on construction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flatloops.errors import InvalidParameter


def _positive_vector(name: str, value, n: int) -> np.ndarray:
    arr = np.array(value, dtype=float).reshape(-1)
    if arr.size == 1:
        arr = np.full(n, arr.item())
    if arr.size != n:
        raise InvalidParameter(f"{name} needs {n} entries (one per axis) or 1, got {arr.size}")
    bad = [float(x) for x in arr if not (np.isfinite(x) and x > 0)]
    if bad:
        raise InvalidParameter(f"{name} entries must be finite and > 0, got {bad[0]:g}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Gains:
    """Diagonal gains :math:`K_1` (stage 1) and :math:`K_2` (stage 2) [1/s].

    Args:
        k1, k2: one entry per axis, or a single value for all; every entry finite and > 0.
        n: number of axes.
    """

    k1: np.ndarray
    k2: np.ndarray

    @classmethod
    def of(cls, k1, k2, n: int) -> Gains:
        return cls(_positive_vector("k1", k1, n), _positive_vector("k2", k2, n))

    def __post_init__(self):
        n = np.size(self.k1)
        object.__setattr__(self, "k1", _positive_vector("k1", self.k1, n))
        object.__setattr__(self, "k2", _positive_vector("k2", self.k2, n))
