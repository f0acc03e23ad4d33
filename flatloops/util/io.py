"""Files that are complete or absent: atomic writes, a writability probe for output folders,
and the cleanup of temporary files that dead processes left.

Every file flatloops writes whole (JSON, Markdown, recordings) is first written to
``.<name>.<pid>-<token>.tmp`` in the same folder and renamed over ``<name>`` when complete, with
Ctrl-C held off meanwhile. A process killed with ``kill -9`` can leave such a file behind: the next
run that writes into that folder removes those whose process is gone
(:func:`remove_stale_temporaries`, called by :func:`ensure_writable`).
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from pathlib import Path

from flatloops.errors import InvalidParameter
from flatloops.util.interrupts import deferred_interrupt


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


_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-[a-z0-9_]+\.tmp$")


def temporary_path(path: str | Path) -> Path:
    """A fresh temporary name beside ``path``, carrying this process's id:
    ``.<name>.<pid>-<token>.tmp``."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}-{next(tempfile._get_candidate_names())}.tmp")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Remove the temporary files in ``folder`` whose writing process no longer exists; return
    them."""
    removed = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _TEMPORARY.match(entry.name)
        if match and int(match["pid"]) != os.getpid() and not _alive(int(match["pid"])):
            try:
                entry.unlink()
                removed.append(entry)
            except OSError:
                pass
    return removed


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically: a temporary file renamed over it, Ctrl-C held."""
    path = Path(path)
    with deferred_interrupt():
        tmp = temporary_path(path)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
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
    :class:`InvalidParameter` naming ``option`` and the folder otherwise. Stale temporary files
    of dead runs in that folder are removed."""
    if str(path) == "":
        raise InvalidParameter(f"{option} is empty; give a file name")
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
    remove_stale_temporaries(folder)
    return path
