"""MuJoCo's passive-force callback is one global slot per process: share it between plants.

:func:`register` hands a model's Python callback to a dispatcher installed in ``mjcb_passive``;
the dispatcher calls the callback of the model being stepped and nothing for any other model, so
an arm and an AUV can run in one process as if each were alone. :func:`register_native` does the
same for a C callback (a ctypes function): while only C callbacks are registered, the slot holds
the C function itself and no Python runs inside the physics step (the C callback must itself
ignore models it does not serve, as ``flatloops/native/hydrodynamics.c`` does); with Python ones
too, the dispatcher calls the C one through ctypes. :func:`unregister` removes either; the slot
is cleared when no callback is left.

Compiling a model (``MjModel.from_xml_path`` and friends) runs MuJoCo's forward dynamics on
models that have no Python object yet, and any Python ``mjcb_passive`` then makes the compiler
fail ("Python exception raised"). Compile inside :func:`suspended` (as
:func:`flatloops.plants.base.load_model` does) while a callback may be installed.
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import mujoco

from flatloops.errors import FlatloopsError

PassiveCallback = Callable[[mujoco.MjModel, mujoco.MjData], None]
_callbacks: dict[int, PassiveCallback] = {}
_native: dict[int, ctypes._CFuncPtr] = {}
_slot = None  # what flatloops put in mjcb_passive


def _dispatch(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    callback = _callbacks.get(model._address)
    if callback is not None:
        callback(model, data)
        return
    function = _native.get(model._address)
    if function is not None:
        function(model._address, data._address)


def _address(function) -> int | None:
    """The C address of a ctypes function, None for anything else."""
    if not isinstance(function, ctypes._CFuncPtr):
        return None
    return ctypes.cast(function, ctypes.c_void_p).value


def _check_slot() -> None:
    current = mujoco.get_mjcb_passive()
    if current is None or current is _dispatch or current is _slot:
        return
    if _address(current) is None or _address(current) != _address(_slot):
        raise FlatloopsError("mjcb_passive is held by code outside flatloops; refusing to replace it")


def _install() -> None:
    global _slot
    if _callbacks:
        _slot = _dispatch
    elif _native:
        functions = {_address(f): f for f in _native.values()}
        if len(functions) > 1:  # two different C callbacks: only the dispatcher can serve both
            _slot = _dispatch
        else:
            _slot = next(iter(functions.values()))
    else:
        _slot = None
    mujoco.set_mjcb_passive(_slot)


def register(model: mujoco.MjModel, callback: PassiveCallback) -> None:
    """Call ``callback`` in the passive-force stage of every ``mj_step``/``mj_forward`` of
    ``model`` (and of no other model)."""
    _check_slot()
    if model._address in _callbacks or model._address in _native:
        raise FlatloopsError("this MjModel has a passive callback already")
    _callbacks[model._address] = callback
    _install()


def register_native(model: mujoco.MjModel, function: ctypes._CFuncPtr) -> None:
    """As :func:`register` for a C callback ``void f(const mjModel*, mjData*)`` (a ctypes
    function), which must do nothing for models it does not serve."""
    _check_slot()
    if model._address in _callbacks or model._address in _native:
        raise FlatloopsError("this MjModel has a passive callback already")
    function.argtypes, function.restype = [ctypes.c_void_p, ctypes.c_void_p], None
    _native[model._address] = function
    _install()


def register_preferring_native(model: mujoco.MjModel, callback: PassiveCallback,
                               function: ctypes._CFuncPtr | None) -> bool:
    """Register the C callback ``function`` for ``model`` where there is one, else the Python
    ``callback`` (the reference, and the fallback); True when the C one serves."""
    if function is not None:
        register_native(model, function)
        return True
    register(model, callback)
    return False


def unregister(model: mujoco.MjModel) -> None:
    """Remove the callback of ``model``; clear the global slot when none is left."""
    _callbacks.pop(model._address, None)
    _native.pop(model._address, None)
    _check_slot()
    _install()


def registered() -> int:
    """How many models have a callback now (Python or C)."""
    return len(_callbacks) + len(_native)


def python_callbacks() -> int:
    """How many models have a Python callback now (they cannot run in a batch's C threads)."""
    return len(_callbacks)


def is_native(model: mujoco.MjModel) -> bool:
    """Whether ``model``'s callback is a C one."""
    return model._address in _native


@contextmanager
def suspended() -> Iterator[None]:
    """Empty the ``mjcb_passive`` slot inside the block (to compile models), then restore it."""
    current = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(None)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(current)
