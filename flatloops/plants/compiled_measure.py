r"""The AUV plant's measurement of many copies in C (``flatloops/native/planar_measure.c``).

A batch measures every copy at every control instant (:meth:`~flatloops.plants.auv.AUVPlant.measure_rows`):
the heading's cosine and sine per copy through :func:`math.cos` (which is what makes the rows
bitwise the single run's :meth:`~flatloops.plants.auv.AUVPlant.measure`) and a dozen array
operations, about 24 us for 64 copies. The kernel does the same arithmetic in one call, about
5 us: the batch's ``qpos`` and ``qvel`` are copied into arrays whose addresses were taken once
(``np.copyto``, any strides), the results copied out (the callers keep them). Every value is
bitwise the NumPy form's (the C file says why; ``tests/test_native.py`` holds it); where no
kernel can be had the plant runs the NumPy form, with the same bits.
"""

from __future__ import annotations

import ctypes

import numpy as np

from flatloops import native


class PlanarMeasure:
    """``(x13, x46)`` of copies from their ``qpos`` (copies, nq) and ``qvel`` (copies, nv), with
    ``index`` the qpos addresses of x, y and yaw, then the qvel addresses of x, y and yaw."""

    def __init__(self, library: ctypes.CDLL, index, nq: int, nv: int):
        self._f = f = library.planar_measure
        f.argtypes = [ctypes.c_void_p] * 3 + [ctypes.c_long] * 2 + [ctypes.c_void_p] * 2 + [ctypes.c_long]
        f.restype = None
        self._index = np.array(index, dtype=np.int64)
        assert self._index.shape == (6,) and ctypes.sizeof(ctypes.c_long) == 8
        self._address = self._index.ctypes.data
        self._nq, self._nv = nq, nv
        self._buffers: dict[int, tuple] = {}  # per copy count: arrays and their addresses

    def _for(self, copies: int) -> tuple:
        b = self._buffers.get(copies)
        if b is None:
            arrays = (np.zeros((copies, self._nq)), np.zeros((copies, self._nv)),
                      np.zeros((copies, 3)), np.zeros((copies, 3)))
            b = self._buffers[copies] = (arrays, [a.ctypes.data for a in arrays])
        return b

    def __call__(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        copies = len(qpos)
        (q, v, x13, x46), (aq, av, a13, a46) = self._for(copies)
        np.copyto(q, qpos)
        np.copyto(v, qvel)
        self._f(aq, av, self._address, self._nq, self._nv, a13, a46, copies)
        return x13.copy(), x46.copy()


def planar_measure(index, nq: int, nv: int) -> PlanarMeasure | None:
    """The kernel for a planar plant with these addresses (:class:`PlanarMeasure`), or None
    where it cannot be had (announced once per process)."""
    library = native.load("planar_measure")
    return None if library is None else PlanarMeasure(library, index, nq, nv)
