"""Where the MJCF models live, installed or in a source checkout.

``pip install .`` copies the top-level ``assets/`` folder into the wheel as the package
``flatloops.assets`` (see ``pyproject.toml``); a source checkout run with ``python -m bench``
from the repository root finds them beside the ``flatloops/`` folder instead.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

from flatloops.errors import UnknownName


@functools.cache
def assets_dir() -> Path:
    """The folder that holds the MJCF models (found once per process: every case asks)."""
    spec = importlib.util.find_spec("flatloops.assets")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parents[2] / "assets"


def asset_path(name: str) -> Path:
    """Absolute path of the asset file ``name`` (e.g. ``"planar_arm.xml"``)."""
    path = assets_dir() / name
    if not path.is_file():
        known = ", ".join(sorted(p.name for p in assets_dir().glob("*.xml")))
        raise UnknownName(f"no asset {name!r} in {assets_dir()}; known: {known}")
    return path
