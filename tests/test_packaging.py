"""A plain (non-editable) install carries the models, the thresholds and every module."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from conftest import REPO


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    build = tmp_path_factory.mktemp("build")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "--no-build-isolation",
         "-q", "-w", str(out)],
        check=True, capture_output=True, text=True, cwd=build,
    )
    (path,) = out.glob("flatloops-*.whl")
    return path


def test_wheel_holds_assets_thresholds_and_all_modules(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"flatloops/assets/planar_arm.xml", "bench/thresholds.json", "flatloops/py.typed",
            "flatloops/native/rnea_jets.c", "flatloops/assets/policies/arm.npz",
            "flatloops/assets/policies/auv.npz"} <= names
    for package in ("flatloops", "bench"):
        for source in (REPO / package).rglob("*.py"):
            assert source.relative_to(REPO).as_posix() in names
    assert not any(name.startswith("tests/") for name in names)


def test_installed_package_finds_its_models_outside_the_source_tree(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    code = ("from flatloops.parameters.mjcf import asset_path; print(asset_path('planar_arm.xml'))\n"
            "from flatloops.controllers.learned import policy_for, policy_path\n"
            "policy_for('auv'); print(policy_path('auv'))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env={"PYTHONPATH": str(site), "PATH": ""}, check=True).stdout.split()
    assert [Path(p) for p in out] == [site / "flatloops" / "assets" / "planar_arm.xml",
                                      site / "flatloops" / "assets" / "policies" / "auv.npz"]


def test_rerun_is_imported_only_to_record(tmp_path):
    """Importing rerun costs 0.5-1 s per process: a run, a suite row and the command line's
    imports do without it; recording loads it."""
    code = ("import sys\n"
            "import bench.cli, bench.suite\n"
            "from flatloops.runner.case import run_case, record_case\n"
            "from flatloops.runner.evaluation import run_row\n"
            "r = run_case('arm', 3, duration=0.2)\n"
            "case = {'system': 'auv', 'controller': 'pd', 'scenario': 'nominal', 'trajectory': 1}\n"
            "run_row(dict(case, seed=0), 0.2, None)\n"
            "assert 'rerun' not in sys.modules, 'rerun was imported without recording'\n"
            f"record_case(r, {str(tmp_path / 'r.rrd')!r})\n"
            "assert 'rerun' in sys.modules\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_the_test_lock_pins_every_dependency_within_its_range():
    """constraints-test.txt (the README's test command installs with it) pins each runtime and
    test dependency of pyproject.toml at a version its range admits: a range changed without
    regenerating the lock fails here."""
    import tomllib

    from packaging.requirements import Requirement

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    pins = {}
    for line in (REPO / "constraints-test.txt").read_text().splitlines():
        if line and not line.startswith((" ", "#")):
            name, _, version = line.partition("==")
            pins[name.strip().lower().replace("_", "-")] = version.strip()
    for text in [*project["dependencies"], *project["optional-dependencies"]["test"]]:
        req = Requirement(text)
        name = req.name.lower().replace("_", "-")
        assert name in pins, f"{name} is not in constraints-test.txt: regenerate it (README)"
        assert req.specifier.contains(pins[name], prereleases=True), (name, pins[name], str(req.specifier))


def test_the_test_extra_holds_the_mpc_extra_as_pinned():
    """CI runs the MPC baselines: the test extra names every requirement of the mpc extra, with the
    same pins (pin 4.0.0: see pyproject.toml)."""
    import tomllib

    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert set(extras["mpc"]) <= set(extras["test"])
    assert "pin==4.0.0" in extras["mpc"]
