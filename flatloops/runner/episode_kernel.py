r"""A batched episode's bookkeeping of an instant in C (``flatloops/native/episode.c``).

While every copy of a :class:`~flatloops.runner.batch.BatchEpisode` runs, an instant's records
(u, e13, e46, V), the bound that rules out a runaway, the inputs held on the actuators (with the
input bias) and the reset check after the physics step are a dozen NumPy operations on small
arrays; run between two physics steps of 64 copies, whose data has just left the cache, they
cost about as much as the law (half the Python of the AUV's instant, measured in situ). The
kernel does them in one call, with the same IEEE operations on the same numbers, so every
record and input is bitwise the NumPy form's (``tests/test_batch.py`` holds a batch with the
kernel to one without it). Where a bound fails, copies end or the episode delays its inputs,
the episode runs its NumPy form, which decides; where no kernel can be had, always.
"""

from __future__ import annotations

import ctypes

import numpy as np

from flatloops import native

#: the descriptor's slots, in the order of the enum in episode.c
_SLOTS = ("copies", "size", "m", "n", "ns", "nq", "nv", "u", "star", "v", "x13", "x46", "p",
          "hist_u", "hist_e13", "hist_e46", "hist_v", "samples", "bias", "ctrl", "time", "act",
          "before", "qpos", "qvel", "qpos_out", "qvel_out")


def _rows(view: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The addresses of rows ``rows`` of a batch's bound view (each row contiguous)."""
    return view.ctypes.data + np.asarray(rows, np.int64) * view.strides[0]


class EpisodeKernel:
    """The kernel of one episode: its descriptor, its buffers and the C functions.

    Args:
        episode: the :class:`~flatloops.runner.batch.BatchEpisode` (histories, parts, bias).
        library: the loaded ``episode`` kernel.
    """

    def __init__(self, episode, library: ctypes.CDLL):
        e = episode
        copies, m, n = e.copies, e.inputs, e.n
        ns = e._n_state
        nq, nv = e.plants[0].model.nq, e.plants[0].model.nv
        self._buffers = native.Buffers([(copies, m), (copies, n), (copies,), (copies, ns), (copies, ns),
                                        (copies, n), (copies,), (copies, nq), (copies, nv)])
        b = self._buffers.addresses
        self.qpos, self.qvel = self._buffers.arrays[7], self._buffers.arrays[8]  #: the gathered state
        ctrl, time, qpos, qvel = (np.empty(copies, np.int64) for _ in range(4))
        for part in e._parts:
            local = np.arange(len(part.rows))
            ctrl[part.rows], time[part.rows] = _rows(part.ctrl, local), _rows(part.time, local)
            qpos[part.rows], qvel[part.rows] = _rows(part.qpos, local), _rows(part.qvel, local)
        act = np.asarray(e.plants[0].actuator_index, np.int64)
        self._keep = (ctrl, time, qpos, qvel, act)  # the descriptor holds their addresses (the
        # histories and bias it points to are the episode's, which holds this kernel)
        values = dict(copies=copies, size=e.u.shape[1], m=m, n=n, ns=ns, nq=nq, nv=nv,
                      u=b[0], star=b[1], v=b[2], x13=b[3], x46=b[4], p=b[5],
                      hist_u=e.u.ctypes.data, hist_e13=e.e13.ctypes.data, hist_e46=e.e46.ctypes.data,
                      hist_v=e.lyapunov.ctypes.data, samples=e.samples.ctypes.data,
                      bias=e.bias.ctypes.data if e._biased_any else 0, ctrl=ctrl.ctypes.data,
                      time=time.ctypes.data, act=act.ctypes.data, before=b[6],
                      qpos=qpos.ctypes.data, qvel=qvel.ctypes.data, qpos_out=b[7], qvel_out=b[8])
        self._descriptor = np.array([values[name] for name in _SLOTS], np.int64)
        self._d = self._descriptor.ctypes.data
        record, resets, gather = library.episode_record, library.episode_resets, library.episode_gather
        record.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double] + [ctypes.c_int64] * 4
        record.restype = ctypes.c_int64
        resets.argtypes, resets.restype = [ctypes.c_void_p], ctypes.c_int64
        gather.argtypes, gather.restype = [ctypes.c_void_p], None
        self._record, self._resets, self._gather = record, resets, gather
        self.before = self._buffers.arrays[6]  #: each copy's time before the last step

    def record(self, k: int, u, star, v, x13, x46, p, hold: bool, safe_u: float, safe_v: float) -> bool:
        """Record instant ``k`` of every copy (rows: ``u``, the setpoint ``star`` or None, V
        ``v`` or None, the true ``x13``, the seen ``x46``, the reference position ``p``); True
        where no copy can have run away (every :math:`|u|` below ``safe_u``, V below
        ``safe_v``), and then, with ``hold``, the inputs are on the actuators; False: nothing
        more was done."""
        arrays = self._buffers.arrays
        np.copyto(arrays[0], u)
        np.copyto(arrays[3], x13)
        np.copyto(arrays[4], x46)
        np.copyto(arrays[5], p)
        if star is not None:
            np.copyto(arrays[1], star)
        if v is not None:
            np.copyto(arrays[2], v)
        return bool(self._record(self._d, safe_u, safe_v, k, star is not None, v is not None, hold))

    def resets(self) -> int:
        """How many copies MuJoCo reset in the last step (their time is not past :attr:`before`)."""
        return self._resets(self._d)

    def gather(self) -> tuple[np.ndarray, np.ndarray]:
        """Every copy's ``qpos`` and ``qvel`` from its physics batch, rows in copy order (the
        arrays are this kernel's, overwritten at the next call)."""
        self._gather(self._d)
        return self.qpos, self.qvel


def episode_kernel(episode) -> EpisodeKernel | None:
    """The kernel of ``episode``, or None where it cannot be had (announced once per process)."""
    library = native.load("episode")
    return None if library is None else EpisodeKernel(episode, library)
