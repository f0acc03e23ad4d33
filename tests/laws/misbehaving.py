"""Controllers that misbehave from t = 0.2 s on (a PD law until then), as outside code can: for
the tests of what a benchmark owes the other laws in a suite (tests/test_misbehaving.py). Loaded
as ``misbehaving:NAME`` with this folder on the path."""

from __future__ import annotations

import ctypes
import os
import sys
import time

import numpy as np

from flatloops.controllers import Controller

FROM = 0.2  #: [s] the misbehaviour's start


class _Law(Controller):
    def step(self, t, x13, x46, ref):
        if t >= FROM:
            self.misbehave()
        return -(x13 - ref.p) * 10.0 - x46

    def misbehave(self) -> None:
        raise NotImplementedError


class Hangs(_Law):
    """Sleeps in its step (a Python sleep: the GIL is released)."""

    def misbehave(self):
        time.sleep(3600)


class BlocksInC(_Law):
    """Blocks in a C call that releases the GIL (libc's sleep through ctypes)."""

    def misbehave(self):
        ctypes.CDLL(None).sleep(3600)


class Exits(_Law):
    """Ends its process at once, with exit code 7."""

    def misbehave(self):
        os._exit(7)


class Segfaults(_Law):
    """Reads address 0 in C: SIGSEGV."""

    def misbehave(self):
        ctypes.string_at(0)


class CallsSysExit(_Law):
    """``sys.exit(0)``: a SystemExit raised by the controller's own code."""

    def misbehave(self):
        sys.exit(0)


class RaisesKeyboardInterrupt(_Law):
    """Raises KeyboardInterrupt itself (not the user's Ctrl-C)."""

    def misbehave(self):
        raise KeyboardInterrupt


class Slow(_Law):
    """Returns from every step, but takes 20 ms for it from t = 0.2 s on."""

    def misbehave(self):
        time.sleep(0.02)


class ExitsInBuild(Controller):
    """``sys.exit(0)`` while it is built."""

    def __init__(self, setup):
        sys.exit(0)

    def step(self, t, x13, x46, ref):
        return np.zeros(len(x13))
