"""The versions flatloops needs of the libraries it is built on, checked when it is imported.

pip keeps an installed package that satisfies a requirement, so an environment can hold a
MuJoCo or Pinocchio that ``pip install`` accepted but that lacks what flatloops calls (mujoco
3.2.7 has no ``MjSpec.joint``; ``mujoco.batch`` arrived in 3.17). :func:`check` refuses such an
environment up front, in one line naming the installed and the needed version, instead of a
traceback from deep inside a run. :data:`FLOORS` are the lower bounds of ``pyproject.toml``
(a test holds them equal), each a version CI runs the smoke tests at (``.ci/run``'s floors
environment).
"""

from __future__ import annotations

import re
from importlib import metadata

from flatloops.errors import FlatloopsError

#: the lowest version of each library checked at import, as pyproject.toml declares it
FLOORS = {"mujoco": "3.17", "pin": "3.3.1", "numpy": "2.2"}


class DependencyTooOld(FlatloopsError, ImportError):
    """An installed library older than flatloops needs; the message names both versions."""


def version_tuple(text: str) -> tuple[int, ...]:
    """``"3.17.0"`` -> ``(3, 17, 0)``: the leading release numbers of a version (a pre- or
    post-release suffix is dropped)."""
    numbers = re.match(r"\d+(\.\d+)*", text)
    return tuple(int(n) for n in numbers.group(0).split(".")) if numbers else ()


def too_old(installed: str, floor: str) -> bool:
    """Whether ``installed`` is below ``floor`` (missing parts count as 0: 3.17 == 3.17.0)."""
    have, need = version_tuple(installed), version_tuple(floor)
    width = max(len(have), len(need))
    return have + (0,) * (width - len(have)) < need + (0,) * (width - len(need))


def check(floors: dict[str, str] = FLOORS) -> None:
    """Raise :class:`DependencyTooOld` for the first installed library of ``floors`` below its
    floor (one not installed is left to the import that needs it)."""
    for name, floor in floors.items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
        if too_old(installed, floor):
            raise DependencyTooOld(f"flatloops needs {name} >= {floor}, and {name} {installed} is installed: "
                                   f"pip install --upgrade '{name}>={floor}'")
