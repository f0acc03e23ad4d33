"""The diagonal gains :math:`K_1, K_2, \\dots, K_n` of the successive loops, one per stage,
validated on construction."""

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
    """Diagonal gains :math:`K_1` (stage 1), :math:`K_2` (stage 2) and, for chains of more than
    two stages, :math:`K_3, \\dots` in ``more`` [1/s].

    Args:
        k1, k2: one entry per axis, or a single value for all; every entry finite and > 0.
        n: number of axes.
        more: the gains of stages 3, 4, ..., each like k1.
    """

    k1: np.ndarray
    k2: np.ndarray
    more: tuple[np.ndarray, ...] = ()

    @classmethod
    def of(cls, k1, k2, n: int, *more) -> Gains:
        return cls(_positive_vector("k1", k1, n), _positive_vector("k2", k2, n),
                   tuple(_positive_vector(f"k{i + 3}", k, n) for i, k in enumerate(more)))

    def __post_init__(self):
        n = np.size(self.k1)
        object.__setattr__(self, "k1", _positive_vector("k1", self.k1, n))
        object.__setattr__(self, "k2", _positive_vector("k2", self.k2, n))
        object.__setattr__(self, "more", tuple(_positive_vector(f"k{i + 3}", k, n)
                                               for i, k in enumerate(self.more)))

    @property
    def stages(self) -> tuple[np.ndarray, ...]:
        """:math:`(K_1, K_2, \\dots)`, one per stage."""
        return (self.k1, self.k2, *self.more)
