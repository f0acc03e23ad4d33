r"""The vehicles' measurement of many copies in C (``flatloops/native/planar_measure.c``,
``rov_measure.c``).

A batch measures every copy at every control instant (the plants' ``measure_rows``). The AUV's
NumPy form takes the heading's cosine and sine per copy through :func:`math.cos` (which keeps
the rows bitwise the single run's ``measure``) and a dozen array operations, about 24 us for 64
copies; the ROV's runs its quaternion-to-Euler conversion per copy in Python floats, about 6 us
a copy. A kernel does the same arithmetic in one call: the batch's ``qpos`` and ``qvel`` are
copied into arrays whose addresses were taken once (``np.copyto``, any strides), the results
copied out (the callers keep them). Every value is bitwise the Python form's (the C files say
why; ``tests/test_native.py`` holds it); where no kernel can be had the plants run their Python
form, with the same bits.
"""

from __future__ import annotations

import ctypes

import numpy as np

from flatloops import native


class _Measure:
    """``(x13, x46)`` of copies from their ``qpos`` (copies, nq) and ``qvel`` (copies, nv)
    through C function ``function`` (``(qpos, qvel, *ints, x13, x46, copies)``, ``ints`` the
    plant's addresses and sizes), ``n`` entries each."""

    def __init__(self, function, ints, nq: int, nv: int, n: int):
        self._f = function
        function.argtypes = ([ctypes.c_void_p] * 2 + [ctypes.c_long] * len(ints)
                             + [ctypes.c_void_p] * 2 + [ctypes.c_long])
        function.restype = ctypes.c_long
        self._ints = tuple(int(i) for i in ints)
        self._buffers: dict[int, native.Buffers] = {}  # per copy count: qpos, qvel, x13, x46
        self._shapes = lambda copies: [(copies, nq), (copies, nv), (copies, n), (copies, n)]

    def __call__(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The measured rows, or None where the kernel declines (the caller's Python form then
        runs: it raises where that form raises)."""
        copies = len(qpos)
        b = native.Buffers.cached(self._buffers, copies, self._shapes).fill(qpos, qvel)
        (_, _, x13, x46), (aq, av, a13, a46) = b.arrays, b.addresses
        if self._f(aq, av, *self._ints, a13, a46, copies):
            return None
        return x13.copy(), x46.copy()


class MeasureKernel(native.Lazy):
    """A plant's compiled ``measure_rows``: ``make(*args)`` (:func:`planar_measure`,
    :func:`rov_measure`) on first use (:class:`flatloops.native.Lazy`)."""

    def rows(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The kernel's rows, or None: the plant's Python form is to run."""
        kernel = self.get()
        return None if kernel is None else kernel(qpos, qvel)


def planar_measure(index, nq: int, nv: int) -> _Measure | None:
    """The AUV's kernel, ``index`` the qpos addresses of x, y and yaw, then the qvel addresses of
    x, y and yaw; None where it cannot be had (announced once per process)."""
    library = native.load("planar_measure")
    return None if library is None else _Measure(library.planar_measure, [*index, nq, nv], nq, nv, 3)


def rov_measure(q: int, v: int, nq: int, nv: int) -> _Measure | None:
    """The ROV's kernel, ``q`` and ``v`` the addresses of its free joint's positions and
    velocities; None where it cannot be had (announced once per process)."""
    library = native.load("rov_measure")
    return None if library is None else _Measure(library.rov_measure, [q, v, nq, nv], nq, nv, 6)
