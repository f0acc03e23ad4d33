"""The ROV's hydrodynamics callback in C (``flatloops/native/rov_hydrodynamics.c``), bitwise the
Python one (:class:`~flatloops.plants.rov_hydrodynamics.ROVHydrodynamics`, the reference).

As for the planar AUV (:mod:`flatloops.plants.native_hydrodynamics`): the C callback finds its
indices and constants in the model's custom numeric field ``flatloops_rov``, which
:func:`install` fills (:func:`layout`), so that several ROV plants with different parameters run
side by side, and in :class:`mujoco.batch.Batch`'s C threads. The Python callback stays where
the C one cannot serve (no C compiler, announced once; ``FLATLOOPS_NATIVE=0``; inside
:func:`~flatloops.plants.native_hydrodynamics.python_reference`).
"""

from __future__ import annotations

import ctypes

import mujoco

from flatloops import native
from flatloops.plants import native_hydrodynamics

FIELD = "flatloops_rov"
LAYOUT = 1


def library() -> ctypes.CDLL | None:
    """The compiled callback, or None (announced once) when it cannot be built."""
    return native.load("rov_hydrodynamics", ("-I" + native_hydrodynamics.include_dir(),), mujoco.__version__)


def layout(hydro) -> list[float]:
    """The numeric field's contents for ``hydro`` (a
    :class:`~flatloops.plants.rov_hydrodynamics.ROVHydrodynamics`), in the C file's
    order."""
    mass, inertia, added, lin, quad, weight, buoyancy, rb, diag = hydro._constants
    values = [float(LAYOUT), hydro.qpos_adr, hydro.dof_adr, *hydro.actuators,
              *(lo for lo, _ in hydro.ranges), *(hi for _, hi in hydro.ranges),
              mass, *inertia, *added, *lin, *quad, weight, buoyancy, *rb, *diag, *hydro.gravity,
              *(x for row in hydro.allocation for x in row), *hydro.current]
    waves = hydro.waves
    if waves is None:
        values += [0.0] + [0.0] * 6 + [1.0] * 6 + [0.0] * 6
    else:
        values += [1.0, *waves.amplitude, *waves.period, *waves.phase]
    failure = hydro.failure
    values += [0.0, 0.0] if failure is None else [float(failure.thruster), float(failure.time)]
    return [float(v) for v in values]


def install(model: mujoco.MjModel, hydro) -> ctypes._CFuncPtr | None:
    """Write ``hydro``'s layout into ``model``'s field and return the C callback, or None when
    the C path cannot serve this model (then the caller registers the Python callback)."""
    return native_hydrodynamics.install_layout(model, FIELD, layout(hydro), library, "rov")
