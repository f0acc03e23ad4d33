"""Pinocchio models parsed once per source and handed out as copies.

Every run builds its controller's model fresh (:meth:`flatloops.systems.System.make_model`); a
sweep of 10,000 runs parsed the same MJCF file 10,000 times (``pinocchio.buildModelFromMJCF``,
0.38 ms on the planar arm) where a copy of the parsed model (``pinocchio.Model(model)``, the
C++ copy constructor: every array its own) takes 0.01 ms and is equal to it
(``tests/test_arm_model.py``). A file is parsed again when its size or modification time
changes.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import pinocchio as pin


def model_from_mjcf(path: str | Path) -> pin.Model:
    """A fresh copy of the Pinocchio model of the MJCF file ``path``."""
    stat = os.stat(path)
    return pin.Model(_parsed_mjcf(str(path), stat.st_size, stat.st_mtime_ns))


def model_from_urdf(text: str) -> pin.Model:
    """A fresh copy of the Pinocchio model of the URDF ``text``."""
    return pin.Model(_parsed_urdf(text))


@functools.lru_cache(maxsize=32)
def _parsed_mjcf(path: str, size: int, mtime_ns: int) -> pin.Model:
    return pin.buildModelFromMJCF(path)


@functools.lru_cache(maxsize=32)
def _parsed_urdf(text: str) -> pin.Model:
    return pin.buildModelFromXML(text)
