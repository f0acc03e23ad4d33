r"""The vehicles' columns arithmetic in C (``flatloops/native/auv_columns.c``,
``rov_columns.c``), for batches.

A batch of AUV or ROV runs calls the model's drift (and the AUV's closed-form input) and the
stage-1 map's rate and pull-back (and the ROV's transpose, backstepping's) on columns
(n, copies) at every control instant; in NumPy each call is 10-100 array operations of about a
microsecond whatever the copies. A kernel does each in one call: the inputs are copied into
buffers the library already points to (0.6 us an array; taking an array's own pointer through
``ctypes`` costs 2 us), the outputs are copied out. Every value is bitwise the NumPy form's (the
C files say why; ``tests/test_native.py`` holds it on random states), so a batched run stays
bitwise its single run. Without the kernel (no compiler, ``FLATLOOPS_NATIVE=0``) the models run
their NumPy form, with the same bits.
"""

from __future__ import annotations

import ctypes

import numpy as np

from flatloops import native


class ColumnsKernel:
    """A vehicle's kernel on columns (``rows``, m): its stage-1 map's ``rate`` and
    ``pull_back`` (C functions ``<prefix>_rate``, ``<prefix>_pull_back``) and the model's
    parameters ``params`` (an array the C functions read)."""

    def __init__(self, library: ctypes.CDLL, rows: int, prefix: str, params: np.ndarray):
        self._params = np.ascontiguousarray(params, float)
        self._p = self._params.ctypes.data
        self._buffers: dict[int, native.Buffers] = {}
        self._shapes = lambda copies: [(rows, copies)] * 6  # inputs 0-3, outputs 4-5
        self._library = library
        self._rate = self._function(f"{prefix}_rate", 3)
        self._pull_back = self._function(f"{prefix}_pull_back", 6)

    def _function(self, name: str, pointers: int):
        f = getattr(self._library, name)
        f.argtypes = [ctypes.c_void_p] * pointers + [ctypes.c_long]
        f.restype = None
        return f

    def _in(self, *values) -> native.Buffers:
        """The buffers for these columns (inputs 0-3, outputs 4-5), the values copied in."""
        return native.Buffers.cached(self._buffers, values[0].shape[1], self._shapes).fill(*values)

    def rate(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        b = self._in(x13, x46)
        self._rate(b.addresses[0], b.addresses[1], b.addresses[4], x46.shape[1])
        return b.arrays[4].copy()

    def pull_back(self, x13, x46, w, w_dot) -> tuple[np.ndarray, np.ndarray]:
        b = self._in(x13, x46, w, w_dot)
        a = b.addresses
        self._pull_back(a[0], a[1], a[2], a[3], a[4], a[5], x46.shape[1])
        return b.arrays[4].copy(), b.arrays[5].copy()


#: how many constants each of the AUV's laws in one call takes (AUVColumns.law)
_CONSTANTS = {"ctc": 2, "smc": 4}


class AUVColumns(ColumnsKernel):
    """The AUV model's (:class:`~flatloops.models.auv.AUVModel`, parameters ``params``):
    the planar map, the drift and the closed-form input."""

    def __init__(self, library: ctypes.CDLL, params):
        p = params
        constants = np.array([p.Mu, p.Mv, p.Mr, p.Xu, p.Yv, p.Nr, p.Du, p.Dv, p.Dr])  # auv_columns.c's layout
        super().__init__(library, 3, "planar", constants)
        self._drift, self._input_for = self._function("auv_drift", 3), self._function("auv_input_for", 4)
        self._loops = self._function("auv_loops", 13)
        self._loops.argtypes[7] = ctypes.c_long  # backstepping
        self._loop_buffers: dict[int, native.Buffers] = {}
        # x13, x46, ref (p, v, a), K1 (2 rows), K2, sigma; then u, x46* (2 rows), z1, z2, work
        self._loop_shapes = lambda m: [(3, m), (3, m), (3, 3, m), (2, 3, m), (3, m), (3, m),
                                       (3, m), (2, 3, m), (3, m), (3, m), (5, 3, m)]
        # the laws in one call: their function, and per copies the buffers: x13, x46, ref (p, v, a),
        # the law's constants (_CONSTANTS of them), then its outputs and the work rows
        self._laws = {
            "ctc": (self._function("auv_ctc", 11),
                    lambda m: [(3, m), (3, m), (3, 3, m), (3, m), (3, m),
                               (3, m), (2, 3, m), (3, m), (3, m), (5, 3, m)]),
            "smc": (self._function("auv_smc", 12),
                    lambda m: [(3, m), (3, m), (3, 3, m), (3, m), (3, m), (m,), (m,),
                               (3, m), (3, m), (3, m), (5, 3, m)]),
        }
        self._law_buffers: dict[str, dict[int, native.Buffers]] = {name: {} for name in self._laws}

    def drift(self, x46: np.ndarray) -> np.ndarray:
        b = self._in(x46)
        self._drift(self._p, b.addresses[0], b.addresses[4], x46.shape[1])
        return b.arrays[4].copy()

    def constant_shapes(self, name: str, copies: int) -> tuple | None:
        """The shapes of law ``name``'s constants for ``copies`` copies, or None for a law this
        kernel does not have."""
        law = self._laws.get(name)
        return None if law is None else tuple(law[1](copies)[3:3 + _CONSTANTS[name]])

    def law(self, name: str, x13, x46, reference, constants):
        """``ctc``'s step (``auv_ctc``: ``(u, jet of x46*, e13, e46)``; constants K1, K2) or
        ``smc``'s (``auv_smc``: ``(u, x46*, s)``; constants lam, K2, phi, eta) on columns in one
        call, bitwise the law's NumPy columns form."""
        function, shapes = self._laws[name]
        inputs = (x13, x46, reference, *constants)
        b = native.Buffers.cached(self._law_buffers[name], x46.shape[1], shapes).fill(*inputs)
        function(self._p, *b.addresses, x46.shape[1])
        return tuple(array.copy() for array in b.arrays[len(inputs):-1])  # the last: work rows

    def input_for(self, x46: np.ndarray, x46_dot: np.ndarray) -> np.ndarray:
        b = self._in(x46, x46_dot)
        self._input_for(self._p, b.addresses[0], b.addresses[1], b.addresses[4], x46.shape[1])
        return b.arrays[4].copy()

    def loops(self, x13, x46, reference, k1, k2, disturbance, backstepping: bool):
        """The two-stage successive loops in one call (``auv_loops``): ``(u, jet of x46*, z1,
        z2)``, bitwise :func:`~flatloops.method.loops.successive_loops` stage by stage."""
        m = x46.shape[1]
        inputs = (x13, x46, reference, k1, k2) + (() if disturbance is None else (disturbance,))
        b = native.Buffers.cached(self._loop_buffers, m, self._loop_shapes).fill(*inputs)
        arrays, a = b.arrays, b.addresses
        self._loops(self._p, a[0], a[1], a[2], a[3], a[4], None if disturbance is None else a[5],
                    int(backstepping), a[6], a[7], a[8], a[9], a[10], m)
        return arrays[6].copy(), arrays[7].copy(), arrays[8].copy(), arrays[9].copy()


class ROVColumns(ColumnsKernel):
    """The ROV model's (:class:`~flatloops.models.rov.ROVModel`, parameters ``params``): the
    Euler kinematics (and their transpose) and Fossen's drift."""

    def __init__(self, library: ctypes.CDLL, params):
        p = params
        constants = np.array([p.mass, *p.inertia, *p.added_mass, p.weight - p.buoyancy, p.buoyancy,
                              *p.buoyancy_centre, *p.linear_damping, *p.quadratic_damping,
                              *p.inertia_diagonal], float)
        assert constants.shape == (33,)  # the layout rov_columns.c reads
        super().__init__(library, 6, "euler", constants)
        self._drift, self._transpose = self._function("rov_drift", 4), self._function("euler_transpose", 3)

    def drift(self, x13: np.ndarray, x46: np.ndarray) -> np.ndarray:
        b = self._in(x13, x46)
        self._drift(self._p, b.addresses[0], b.addresses[1], b.addresses[4], x46.shape[1])
        return b.arrays[4].copy()

    def transpose(self, x13: np.ndarray, z: np.ndarray) -> np.ndarray:
        b = self._in(x13, z)
        self._transpose(b.addresses[0], b.addresses[1], b.addresses[4], z.shape[1])
        return b.arrays[4].copy()


#: per kernel file, the class that serves it
_KERNELS = {"auv_columns": AUVColumns, "rov_columns": ROVColumns}


def compiled_columns(name: str, params) -> ColumnsKernel | None:
    """Kernel ``name`` (``auv_columns``, ``rov_columns``) for a model with ``params``, or None
    where it cannot be had (announced once per process)."""
    library = native.load(name)
    return None if library is None else _KERNELS[name](library, params)


class KernelModel:
    """A mixin for a model whose columns arithmetic runs in kernel ``kernel`` (a name of
    :func:`compiled_columns`) where it can be had: ``self._compiled`` (:meth:`lazy_kernel`, made
    in the model's ``__init__``) makes it on the first columns call, or gives None for the NumPy
    form."""

    kernel: str
    params: object
    _compiled: native.Lazy

    def lazy_kernel(self) -> native.Lazy:
        """The holder of this model's kernel, made on first use."""
        return native.Lazy(compiled_columns, self.kernel, self.params)

    def _kernel(self) -> ColumnsKernel | None:
        """The compiled columns arithmetic, or None."""
        return self._compiled.get()


class KernelStage1:
    """A mixin for a stage-1 map whose columns go to ``kernel()`` (the NumPy form of the map
    class beside it in the bases where that is None), bitwise the same."""

    def __init__(self, kernel):
        self._kernel = kernel

    def rate(self, x13, x46):
        if np.ndim(x46) == 2 and self._kernel() is not None:
            return self._kernel().rate(x13, x46)
        return super().rate(x13, x46)

    def pull_back(self, x13, x46, w, w_dot):
        if np.ndim(x46) == 2 and self._kernel() is not None:
            return self._kernel().pull_back(x13, x46, w, w_dot)
        return super().pull_back(x13, x46, w, w_dot)
