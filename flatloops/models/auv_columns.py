r"""The AUV model's columns arithmetic in C (``flatloops/native/auv_columns.c``), for batches.

A batch of AUV runs calls :meth:`~flatloops.models.auv.AUVModel.drift`,
:meth:`~flatloops.models.auv.AUVModel.input_for` and the planar map's
:meth:`~flatloops.method.kinematics.PlanarYaw.rate` and
:meth:`~flatloops.method.kinematics.PlanarYaw.pull_back` on columns (3, copies) at every control
instant; in NumPy each is 10-30 array operations of about a microsecond whatever the copies. The
kernel does each in one call: the inputs are copied into buffers the library already points to
(0.6 us an array; taking an array's own pointer through ``ctypes`` costs 2 us), the outputs are
copied out. Every value is bitwise the NumPy form's (the C file says why; the tests hold it on
random states), so a batched run stays bitwise its single run. Without the kernel (no compiler,
``FLATLOOPS_NATIVE=0``) the NumPy form runs, with the same bits.
"""

from __future__ import annotations

import ctypes

import numpy as np

from flatloops import native

_long = ctypes.c_long


class _Buffers:
    """Buffers of shape (3, m) (``count`` of them) and their addresses, for one number of copies."""

    def __init__(self, m: int, count: int):
        self.arrays = [np.zeros((3, m)) for _ in range(count)]
        self.addresses = [a.ctypes.data for a in self.arrays]


class AUVColumns:
    """The kernel's four functions for the model with parameters ``params``
    (:class:`~flatloops.parameters.auv.AUVParameters`), on columns (3, m)."""

    def __init__(self, library: ctypes.CDLL, params):
        p = params
        self._params = np.array([p.Mu, p.Mv, p.Mr, p.Xu, p.Yv, p.Nr, p.Du, p.Dv, p.Dr], float)
        self._p = self._params.ctypes.data
        self._buffers: dict[int, _Buffers] = {}
        self._drift, self._input_for = library.auv_drift, library.auv_input_for
        self._rate, self._pull_back = library.planar_rate, library.planar_pull_back
        for f, pointers in ((self._drift, 3), (self._input_for, 4), (self._rate, 3), (self._pull_back, 6)):
            f.argtypes = [ctypes.c_void_p] * pointers + [_long]
            f.restype = None

    def _for(self, m: int) -> _Buffers:
        buffers = self._buffers.get(m)
        if buffers is None:  # inputs x13, x46, w, w_dot; outputs a, b
            buffers = self._buffers[m] = _Buffers(m, 6)
        return buffers

    def drift(self, x46: np.ndarray) -> np.ndarray:
        b = self._for(x46.shape[1])
        np.copyto(b.arrays[1], x46)
        self._drift(self._p, b.addresses[1], b.addresses[4], x46.shape[1])
        return b.arrays[4].copy()

    def input_for(self, x46: np.ndarray, x46_dot: np.ndarray) -> np.ndarray:
        b = self._for(x46.shape[1])
        np.copyto(b.arrays[1], x46)
        np.copyto(b.arrays[2], x46_dot)
        self._input_for(self._p, b.addresses[1], b.addresses[2], b.addresses[4], x46.shape[1])
        return b.arrays[4].copy()

    def rate(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        b = self._for(x46.shape[1])
        np.copyto(b.arrays[0], x13)
        np.copyto(b.arrays[1], x46)
        self._rate(b.addresses[0], b.addresses[1], b.addresses[4], x46.shape[1])
        return b.arrays[4].copy()

    def pull_back(self, x13, x46, w, w_dot) -> tuple[np.ndarray, np.ndarray]:
        b = self._for(x46.shape[1])
        for k, value in enumerate((x13, x46, w, w_dot)):
            np.copyto(b.arrays[k], value)
        a = b.addresses
        self._pull_back(a[0], a[1], a[2], a[3], a[4], a[5], x46.shape[1])
        return b.arrays[4].copy(), b.arrays[5].copy()


def auv_columns(params) -> AUVColumns | None:
    """The kernel for a model with ``params``, or None where it cannot be had (announced once)."""
    library = native.load("auv_columns")
    return None if library is None else AUVColumns(library, params)
