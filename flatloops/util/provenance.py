"""What made a result: the versions every result file records (a run's JSON, each row of a
suite or sweep, their manifests, recordings), so that any number can be traced to the code and
libraries that produced it.

``flatloops`` is the installed version; ``commit`` the git commit of the source tree flatloops
runs from, where it runs from a git checkout (an editable install), with ``-dirty`` when the
code has uncommitted changes (:data:`CODE`: not the results, docs or tests, so that a committed
suite regenerated in place names the commit it ran), else None (a wheel knows no commit);
``python``, ``mujoco``, ``pin`` and ``numpy`` the versions in use.
"""

from __future__ import annotations

import importlib.metadata
import platform
import subprocess
from functools import cache
from pathlib import Path

#: the packages whose versions change results, besides Python
PACKAGES = ("mujoco", "pin", "numpy")


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


#: what makes the results: a change here marks them ``-dirty``; a change elsewhere (the committed
#: results being regenerated in place, the README, the tests) does not
CODE = ("flatloops", "bench", "assets", "pyproject.toml")


def _commit() -> str | None:
    source = Path(__file__).resolve().parents[2]
    git = ["git", "-C", str(source)]
    try:
        top = subprocess.run([*git, "rev-parse", "--show-toplevel"], capture_output=True, text=True,
                             timeout=5)
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != source:
            return None  # not a checkout of flatloops itself
        out = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        changed = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no", "--", *CODE],
                                 capture_output=True, text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    sha = out.stdout.strip() if out.returncode == 0 else ""
    if not sha:
        return None
    return sha + ("-dirty" if changed.returncode != 0 or changed.stdout.strip() else "")


@cache
def provenance() -> dict[str, str | None]:
    """``{"flatloops", "commit", "python", "mujoco", "pin", "numpy"}``: this process's versions."""
    return {"flatloops": _version("flatloops"), "commit": _commit(), "python": platform.python_version(),
            **{name: _version(name) for name in PACKAGES}}


def describe(made: dict | None) -> str:
    """One line: ``flatloops 0.1.0 (commit 1a2b3c4), Python 3.11.7, mujoco 4.1.0, pin 4.1.0,
    numpy 2.4.6``, or that it was not recorded."""
    if not made:
        return "not recorded (made before flatloops recorded its versions)"
    sha = made.get("commit") or ""
    commit = f" (commit {sha[:10]}{', with changes' if sha.endswith('-dirty') else ''})" if sha else ""
    rest = ", ".join(f"{name} {made.get(name)}" for name in PACKAGES)
    return f"flatloops {made.get('flatloops')}{commit}, Python {made.get('python')}, {rest}"
