"""The AUV's hydrodynamics callback in C (``flatloops/native/hydrodynamics.c``), bitwise the
Python one (:class:`~flatloops.plants.hydrodynamics.Hydrodynamics`, the reference).

The Python callback costs about 25 us of every physics step (four calls per RK4 step, each
crossing into Python), more than MuJoCo's own step. The C one runs inside MuJoCo with no Python
at all. It finds what it needs in the model itself: the custom numeric field
``flatloops_hydrodynamics`` of ``assets/auv.xml``, which :func:`install` fills with the joint and
actuator indices and every constant of the Python callback (:func:`layout`), so that several AUV
plants with different parameters run side by side in one process.

The Python callback stays where the C one cannot serve: no C compiler (announced once, see
:mod:`flatloops.native`), ``FLATLOOPS_NATIVE=0``, a model without the field, or an external force
that is not a :class:`Sinusoids` (an arbitrary Python function of time cannot be called from C).
"""

from __future__ import annotations

import ctypes
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco

from flatloops import native
from flatloops.plants.hydrodynamics import Sinusoids

FIELD = "flatloops_hydrodynamics"
LAYOUT = 1


_use_c = [True]


@contextmanager
def python_reference() -> Iterator[None]:
    """AUV plants built inside the block use the Python callback (for comparisons)."""
    _use_c.append(False)
    try:
        yield
    finally:
        _use_c.pop()


def include_dir() -> str:
    """MuJoCo's C headers, as the Python package ships them."""
    return os.path.join(os.path.dirname(mujoco.__file__), "include")


def library() -> ctypes.CDLL | None:
    """The compiled callback, or None (announced once) when it cannot be built."""
    return native.load("hydrodynamics", ("-I" + include_dir(),), mujoco.__version__)


def layout(hydro) -> list[float] | None:
    """The numeric field's contents for ``hydro`` (a
    :class:`~flatloops.plants.hydrodynamics.Hydrodynamics`), in the C file's
    order; None when its external force cannot be expressed (not None and not
    :class:`Sinusoids`)."""
    force = hydro.external_force
    if force is not None and not isinstance(force, Sinusoids):
        return None
    (mu, mv, mr, xu, yv, nr, du, dv, dr, m, iz, weight, lift, height, zw, zww, m_heave) = hydro._constants
    bounds = []
    for limits in hydro.ranges:
        bounds += [-math.inf, math.inf] if limits is None else [float(limits[0]), float(limits[1])]
    ix, iy, iz_, ipsi = hydro.dofs
    values = [float(LAYOUT), ix, iy, iz_, ipsi, hydro.qpos_heave, hydro.qpos_yaw, *hydro.actuators,
              1.0 if hydro._clipped else 0.0, *bounds,
              mu, mv, mr, xu, yv, nr, du, dv, dr, m, iz, weight, lift, height, zw, zww, m_heave,
              *hydro.current, 0.0 if force is None else 1.0]
    if force is None:
        values += [0.0] * 9
    else:
        values += [*map(float, force.amplitude), *map(float, force.period),
                   *(1.0 if c else 0.0 for c in force.cosine)]
    return [float(v) for v in values]


def install(model: mujoco.MjModel, hydro) -> ctypes._CFuncPtr | None:
    """Write ``hydro``'s layout into ``model``'s field and return the C callback, or None when
    the C path cannot serve this model (then the caller registers the Python callback)."""
    values = layout(hydro)
    if values is None:
        return None
    return install_layout(model, FIELD, values, library, "hydrodynamics")


def install_layout(model: mujoco.MjModel, field: str, values: list[float], load, name: str):
    """Write ``values`` into ``model``'s numeric ``field`` and return the C callback
    ``flatloops_<name>`` of the library ``load()`` gives, or None where the C path cannot serve
    (no such field, ``python_reference``, no library). The library's ``flatloops_<name>_size()``
    must equal the layout's length (a mismatch is a bug: it raises)."""
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, field)
    if index < 0 or not _use_c[-1]:
        return None
    lib = load()
    if lib is None:
        return None
    size = getattr(lib, f"flatloops_{name}_size")()
    if len(values) != size or model.numeric_size[index] < size:
        raise RuntimeError(f"the C {name} layout has {size} entries, Python wrote {len(values)}, "
                           f"the model's field holds {model.numeric_size[index]}")
    start = model.numeric_adr[index]
    model.numeric_data[start:start + size] = values
    return getattr(lib, f"flatloops_{name}")
