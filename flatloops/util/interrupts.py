"""Ctrl-C: keep it from cutting a file in half (the interrupt waits until the write is done), and
tell the user's Ctrl-C from a KeyboardInterrupt a controller raises itself."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_depth: list[int] = []  #: one entry per open block (main thread)


@contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Hold SIGINT inside the block and raise ``KeyboardInterrupt`` after it, if one came.

    Blocks nest: an inner block inside an outer one defers to the outer, so that several writes
    that belong together (a recording and its JSON) complete together. Outside the main thread
    (where handlers cannot be set) the block runs unprotected.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _depth:  # inside an outer block: it holds the interrupt
        _depth.append(1)
        try:
            yield
        finally:
            _depth.pop()
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    _depth.append(1)
    try:
        yield
    finally:
        _depth.pop()
        signal.signal(signal.SIGINT, previous)
    if received:
        raise KeyboardInterrupt


def users_interrupt(exc: BaseException) -> bool:
    """Whether ``exc``, raised out of a controller's ``build`` or ``step``, is the user's Ctrl-C
    (to be passed on) rather than the controller's own doing (its error): a KeyboardInterrupt in
    the main thread of a process that takes Ctrl-C. A run of
    :func:`flatloops.runner.watch.watched` steps in a thread of its own and a worker of
    :mod:`flatloops.runner.pool` ignores SIGINT: there a KeyboardInterrupt is always the
    controller's, as SystemExit and GeneratorExit always are."""
    return (isinstance(exc, KeyboardInterrupt) and threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN)
