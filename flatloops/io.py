"""Files that are complete or absent: atomic JSON, and a writability probe for output folders."""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from pathlib import Path

from flatloops.errors import InvalidParameter
from flatloops.interrupts import deferred_interrupt


def finite_or_none(value):
    """``value`` with every non-finite float (nested in dicts and lists) replaced by None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value


def file_stem(text: str) -> str:
    """``text`` made safe as a file name: characters other than letters, digits, ``.``, ``_``,
    ``+`` and ``-`` become ``-`` (``mypkg.ctrl:My`` -> ``mypkg.ctrl-My``)."""
    return re.sub(r"[^A-Za-z0-9._+-]", "-", text)


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, then rename); inf and nan become
    null so that the file is strict JSON."""
    return write_text(path, json.dumps(finite_or_none(data), indent=2, allow_nan=False) + "\n")


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically: a temporary file renamed over it, Ctrl-C held."""
    path = Path(path)
    with deferred_interrupt():
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    return path


def ensure_writable(path: str | Path, option: str) -> Path:
    """Make the folder of ``path`` and check a file can be created there; raise
    :class:`InvalidParameter` naming ``option`` and the folder otherwise."""
    path = Path(path)
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise InvalidParameter(
            f"{option} {str(path)!r}: cannot write in folder {str(folder)!r} ({reason})"
        ) from None
    if path.is_dir():
        raise InvalidParameter(f"{option} {str(path)!r} is a folder; give a file name")
    return path
