"""The constraints of the lowest versions pyproject.toml declares: ``name==floor`` for each runtime
dependency, the build's (setuptools), and each requirement of the extras named (``python
.ci/floors.py gym test``), so that .ci/run installs exactly the floors in an environment of their
own and runs the smoke tests at them. ``>=X`` gives X, ``==X.*`` X.0, an exact pin itself; a
requirement without a lower bound is an error (every dependency declares one). Of the test extra
only pytest and pytest-xdist are taken (what the smoke tests need; its other floors are the
locked versions CI tests anyway)."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TEST_RUNNER = ("pytest", "pytest-xdist")


def floor(requirement: str) -> str:
    """``"numpy>=2.2"`` -> ``"numpy==2.2"``; the pin of an exact or ``.*`` requirement."""
    name, specs = re.match(r"\s*([A-Za-z0-9_.\-\[\]]+)\s*(.*)", requirement).groups()
    name = name.split("[")[0]
    for spec in specs.split(","):
        spec = spec.strip()
        if spec.startswith(">=") or (spec.startswith("==") and not spec.startswith("===")):
            version = spec[2:].strip().removesuffix(".*")
            return f"{name}=={version + '.0' if spec.endswith('.*') else version}"
    raise SystemExit(f"floors: {requirement!r} declares no lower bound")


def main(extras: list[str]) -> None:
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    project = pyproject["project"]
    requirements = list(project["dependencies"]) + list(pyproject["build-system"]["requires"])
    for extra in extras:
        wanted = project["optional-dependencies"][extra]
        if extra == "test":
            wanted = [r for r in wanted if re.split(r"[<>=!~\s\[]", r, maxsplit=1)[0] in TEST_RUNNER]
        requirements += wanted
    lines = {}
    for requirement in requirements:
        pin = floor(requirement)
        lines.setdefault(pin.split("==")[0].lower(), pin)
    print("\n".join(sorted(lines.values())))


if __name__ == "__main__":
    main(sys.argv[1:])
