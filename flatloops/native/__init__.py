"""Small C kernels for the hot loops, compiled on first use and loaded with :mod:`ctypes`.

Each kernel is one C file beside this module, with a NumPy implementation elsewhere in flatloops
that is the reference: the tests hold the kernel to it to round-off. :func:`load` compiles the
file with the system's C compiler (``$CC``, else ``cc``) into a cache folder
(``$FLATLOOPS_CACHE``, else ``$XDG_CACHE_HOME/flatloops``, else ``~/.cache/flatloops``) under a
name carrying a hash of the source, the headers beside it (``field.h``) and the flags, so that
an edited kernel is rebuilt and a stale one is never loaded; the library is written to a
temporary name and renamed, so that processes building at once never load a half-written file.

Where no kernel can be had (no compiler, a read-only cache, ``FLATLOOPS_NATIVE=0``), :func:`load`
returns None and the caller uses its NumPy implementation; the reason is printed once per
process on standard error, never silently. Flags: ``-O2 -ffp-contract=off`` (no fused
multiply-add, so results do not depend on the CPU), no ``-ffast-math``.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import subprocess
import sys
from pathlib import Path

from flatloops.util.io import temporary_path

FLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
_SOURCES = Path(__file__).resolve().parent
_announced: set[str] = set()


def enabled() -> bool:
    """False when ``FLATLOOPS_NATIVE=0``: every kernel then falls back to NumPy."""
    return os.environ.get("FLATLOOPS_NATIVE", "1") != "0"


def cache_folder() -> Path:
    """Where compiled kernels are kept."""
    if os.environ.get("FLATLOOPS_CACHE"):
        return Path(os.environ["FLATLOOPS_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "flatloops"


def _announce(name: str, reason: str) -> None:
    if name not in _announced:
        _announced.add(name)
        print(f"flatloops: C kernel {name!r} unavailable ({reason}); using the NumPy implementation "
              f"(slower, same results to round-off)", file=sys.stderr)


def build(name: str, flags: tuple[str, ...] = (), tag: str = "") -> Path:
    """Compile ``<name>.c`` into the cache (if not there already) and return the library's path.

    Args:
        flags: more compiler flags (include folders).
        tag: what else the library depends on (a header version), for its cache name.

    Raises:
        OSError: the compiler is missing or failed, or the cache is not writable.
    """
    source = _SOURCES / f"{name}.c"
    compiler = os.environ.get("CC", "cc")
    key = " ".join((compiler, *FLAGS, *flags, tag)) if flags or tag else " ".join((compiler, *FLAGS))
    headers = b"".join(h.read_bytes() for h in sorted(_SOURCES.glob("*.h")))  # what a kernel may include
    digest = hashlib.sha256(source.read_bytes() + headers + key.encode()).hexdigest()[:16]
    target = cache_folder() / f"{name}-{digest}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(target)
    try:
        done = subprocess.run([compiler, *FLAGS, *flags, "-o", str(tmp), str(source), "-lm"],
                              capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ["no message"])[0]
            raise OSError(f"{compiler} failed on {source.name}: {first}")
        os.replace(tmp, target)
    except FileNotFoundError as exc:
        raise OSError(f"no C compiler {compiler!r}") from exc
    except subprocess.TimeoutExpired as exc:
        raise OSError(f"{compiler} took over 120 s") from exc
    finally:
        tmp.unlink(missing_ok=True)
    return target


@functools.cache
def load(name: str, flags: tuple[str, ...] = (), tag: str = "") -> ctypes.CDLL | None:
    """The kernel ``name`` as a loaded library, or None (announced once) when it cannot be had
    (``flags``, ``tag``: as for :func:`build`)."""
    if not enabled():
        _announce(name, "FLATLOOPS_NATIVE=0")
        return None
    try:
        return ctypes.CDLL(str(build(name, flags, tag)))
    except OSError as exc:
        _announce(name, str(exc))
        return None


class Lazy:
    """A kernel made on first use, ``make(*args)``, which gives None where it cannot be had (the
    caller then runs its Python form). ``kernel`` is False until made, then the kernel or None (a
    test sets None for the Python form). A shallow copy of its holder shares it."""

    def __init__(self, make, *args):
        self._make, self._args = make, args
        self.kernel = False

    def get(self):
        """The kernel, made on the first call, or None."""
        if self.kernel is False:
            self.kernel = self._make(*self._args)
        return self.kernel


class Buffers:
    """Arrays a kernel reads and writes, of the given ``shapes``, with their addresses taken
    once: copying an input into one (``np.copyto``, about 0.6 us, any strides) is cheaper than
    handing ``ctypes`` the input's own pointer (``ndarray.ctypes.data``, about 2 us)."""

    def __init__(self, shapes):
        import numpy as np

        self.arrays = [np.zeros(shape) for shape in shapes]
        self.addresses = [a.ctypes.data for a in self.arrays]

    @classmethod
    def cached(cls, cache: dict, copies: int, shapes) -> Buffers:
        """The buffers for ``copies`` in ``cache``, made on first use with the shapes
        ``shapes(copies)`` gives."""
        buffers = cache.get(copies)
        if buffers is None:
            buffers = cache[copies] = cls(shapes(copies))
        return buffers

    def fill(self, *values) -> Buffers:
        """Copy ``values`` into the first arrays, in order (any strides, broadcast as
        ``np.copyto`` does); return these buffers."""
        import numpy as np

        for array, value in zip(self.arrays, values, strict=False):  # the rest are outputs
            np.copyto(array, value)
        return self
