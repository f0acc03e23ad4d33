"""Registries: systems, trajectories (and later controllers, scenarios) are looked up by name."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

from flatloops.errors import DuplicateName, InvalidParameter, UnknownName

T = TypeVar("T")
K = TypeVar("K", str, int)


def split_names(text: str, what: str, known: str, sep: str = ",") -> list[str]:
    """The entries of a list of names (``"a,b"``), refusing none at all, an empty entry and a
    duplicate, never dropping or merging one silently (``known``: what is allowed, for the
    message)."""
    parts = [x.strip() for x in text.split(sep)]
    if not any(parts):
        raise InvalidParameter(f"no {what} given; {known}")
    if "" in parts:
        raise InvalidParameter(f"{text!r} has an empty entry; give {what} names separated by {sep!r}")
    seen = set()
    for part in parts:
        if part in seen:
            raise InvalidParameter(f"{text!r} names {what} {part!r} twice; give each once")
        seen.add(part)
    return parts


class Registry(Generic[K, T]):
    """A named table. ``add`` refuses a duplicate; ``get`` of an unknown key lists the known ones.

    Args:
        kind: what the entries are, for messages (``"system"``, ``"arm trajectory"``).
    """

    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[K, T] = {}

    def add(self, key: K) -> Callable[[T], T]:
        """Decorator: register the decorated object under ``key``."""

        def decorate(obj: T) -> T:
            self.register(key, obj)
            return obj

        return decorate

    def register(self, key: K, obj: T) -> None:
        if key in self._entries:
            raise DuplicateName(f"{self.kind} {key!r} is registered already")
        self._entries[key] = obj

    def get(self, key: K) -> T:
        try:
            return self._entries[key]
        except KeyError:
            known = ", ".join(str(k) for k in self._entries)
            raise UnknownName(f"unknown {self.kind} {key!r}; known: {known}") from None

    def keys(self) -> list[K]:
        return list(self._entries)

    def items(self) -> list[tuple[K, T]]:
        return list(self._entries.items())

    def __contains__(self, key: object) -> bool:
        return key in self._entries

    def __iter__(self) -> Iterator[K]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)
