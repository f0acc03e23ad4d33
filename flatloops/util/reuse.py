"""Things a run holds and the next run may reuse: an FMU's instances, its server processes' slots,
a connection's session numbers. A thing goes back when the object that took it is collected (at
the end of its run), and is handed out again before a new one is made."""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Reuse(Generic[T]):
    """Free things, made by ``make`` when none is free."""

    def __init__(self, make: Callable[[], T]):
        self.make = make
        self.free: list[T] = []

    def take(self, owner: object) -> T:
        """A free thing (else a new one), given back when ``owner`` is collected."""
        thing = self.free.pop() if self.free else self.make()
        weakref.finalize(owner, self.free.append, thing)
        return thing
