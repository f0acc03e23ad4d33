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


_pressed: list[bool] = []  #: a Ctrl-C came inside the open noting block (main thread)


@contextmanager
def noting_interrupts() -> Iterator[None]:
    """In the main thread of a process that takes Ctrl-C: note each real Ctrl-C (SIGINT) in the
    block, then raise KeyboardInterrupt as before, so that :func:`users_interrupt` can tell it
    from a KeyboardInterrupt that code in the block raised itself. Elsewhere, and inside an
    outer block, it does nothing."""
    if threading.current_thread() is not threading.main_thread() or _pressed:
        yield
        return
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous):  # ignored, or not set from Python: nothing to tell apart
        yield
        return

    def note(signum, frame):
        _pressed[0] = True
        previous(signum, frame)

    _pressed.append(False)
    signal.signal(signal.SIGINT, note)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _pressed.clear()


def users_interrupt(exc: BaseException) -> bool:
    """Whether ``exc``, raised out of a controller's ``build`` or ``step``, is the user's Ctrl-C
    (to be passed on) rather than the controller's own doing (its error). Inside
    :func:`noting_interrupts` (the loops and a controller's build hold it), only a real Ctrl-C
    is the user's; outside, any KeyboardInterrupt in the main thread of a process that takes
    Ctrl-C. A run of :func:`flatloops.runner.watch.watched` steps in a thread of its own and a
    worker of :mod:`flatloops.runner.pool` ignores SIGINT: there a KeyboardInterrupt is always
    the controller's, as SystemExit and GeneratorExit always are."""
    if not isinstance(exc, KeyboardInterrupt) or threading.current_thread() is not threading.main_thread():
        return False
    if _pressed:
        return _pressed[0]
    return signal.getsignal(signal.SIGINT) is not signal.SIG_IGN
