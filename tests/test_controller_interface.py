"""The public controller interface: outside controllers by module:attribute, by entry point and
through evaluate; what a controller can reach; the batch fallback; errors; the conformance check."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import REPO, run_bench
from flatloops.controllers import Controller, ControlOutput, LoopedBatch, Setup, SuccessiveLoops, resolve
from flatloops.errors import InvalidParameter
from flatloops.plants.base import MujocoPlant
from flatloops.runner.evaluation import evaluate
from flatloops.testing import check_controller
from flatloops.trajectories import Reference
from flatloops.util.compute_time import without_timing

pytestmark = pytest.mark.floors  # a smoke test at the declared lowest versions too

EXAMPLE = REPO / "examples" / "flatloops-pid"


@pytest.fixture(scope="module")
def example_site(tmp_path_factory) -> Path:
    """The example package installed (not editable, with its entry point) into a folder of its
    own that the subprocesses below put on their path."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(EXAMPLE)], check=True, capture_output=True, timeout=300)
    assert list(target.glob("flatloops_pid-*.dist-info/entry_points.txt"))
    return target


def _env(site: Path) -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(REPO)]), RERUN_STRICT="0")


def _rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _comparable(row: dict) -> dict:
    return {k: v for k, v in without_timing(row).items() if k != "controller"}


def test_outside_controller_by_module_attribute_by_entry_point_and_by_evaluate_give_the_same_rows(
        example_site, tmp_path):
    def suite(controllers: str, out):
        cmd = [sys.executable, "-m", "bench", "suite", "--systems", "arm,auv", "--controllers", controllers,
               "--scenarios", "nominal,noise", "--trajs", "3", "--seeds", "1", "--duration", "1",
               "--jobs", "2", "--out", str(out)]
        return subprocess.run(cmd, cwd=tmp_path, env=_env(example_site), capture_output=True, text=True,
                              timeout=300)

    twice = suite("flatness,pid,flatloops_pid:PID", tmp_path / "twice")  # one controller, one label
    assert twice.returncode == 2 and "are the same controller (labelled 'pid')" in twice.stderr
    proc = suite("flatness,pid", tmp_path / "suite")
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "suite" / "results.jsonl")
    by = {(r["controller"], r["system"], r["scenario"]): r for r in rows}
    assert len(rows) == 2 * 2 * 2
    board = (tmp_path / "suite" / "leaderboard.md").read_text()
    assert "| pid |" in board and "| flatness |" in board
    proc = suite("flatloops_pid:PID", tmp_path / "module")
    assert proc.returncode == 0, proc.stderr
    by_attribute = {(r["system"], r["scenario"]): r for r in _rows(tmp_path / "module" / "results.jsonl")}
    assert {r["controller"] for r in by_attribute.values()} == {"pid"}  # the class's name labels it
    assert {r["controller_source"] for r in by_attribute.values()} == {"flatloops_pid:PID"}
    script = textwrap.dedent("""
        import json, sys
        from flatloops import evaluate
        from flatloops_pid import PID
        rows = evaluate(PID, system=["arm", "auv"], trajectories=[3], scenarios=["nominal", "noise"],
                        duration=1.0)
        print(json.dumps(rows))
    """)
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=_env(example_site),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    evaluated = json.loads(proc.stdout)
    assert len(evaluated) == 4 and {r["controller"] for r in evaluated} == {"pid"}
    for row in evaluated:
        key = (row["system"], row["scenario"])
        by_name, by_module = by[("pid", *key)], dict(by_attribute[key])
        by_module.pop("controller_source")  # (what resolves it in a worker: the rest is the same)
        assert _comparable(row) == _comparable(by_name) == _comparable(by_module)
        assert row["status"] == "ok" and row["metrics"]["rms_e46"] is None  # no diagnostics: absent
    # and it is not flatness by another name
    assert by[("pid", "arm", "nominal")]["metrics"] != by[("flatness", "arm", "nominal")]["metrics"]


def test_outside_controller_runs_from_the_command_line_and_passes_the_conformance_check(example_site,
                                                                                         tmp_path):
    env = _env(example_site)
    run = subprocess.run([sys.executable, "-m", "bench", "ur5", "--traj", "3", "--duration", "1",
                          "--controller", "pid", "--no-record"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "controller pid, scenario nominal" in run.stdout
    metrics = json.loads((tmp_path / "runs" / "ur5-traj3-pid-nominal-d1s.json").read_text())
    assert metrics["settings"]["controller"] == "pid" and metrics["metrics"]["V_floor"] is None
    listed = subprocess.run([sys.executable, "-m", "bench", "--list"], cwd=tmp_path, env=env,
                            capture_output=True, text=True, timeout=120)
    assert "pid" in listed.stdout and "flatloops_pid:PID" in listed.stdout
    check = subprocess.run([sys.executable, "-m", "bench", "check-controller", "pid", "--systems", "arm,auv"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert check.returncode == 0, check.stderr
    assert check.stdout.strip() == "controller 'pid' on arm, auv: all checks passed"


class Spy(SuccessiveLoops):
    """Keeps every object it was given."""

    seen: list = []

    def __init__(self, setup):
        super().__init__(setup)
        Spy.seen.append(setup)

    def step(self, t, x13, x46, ref):
        if len(Spy.seen) < 4:
            Spy.seen.append((t, x13, x46, ref))
        return super().step(t, x13, x46, ref)


def _reachable(roots) -> list:
    """Every object reachable from ``roots`` through instances, containers and arrays (types,
    modules and functions are not followed: they lead to the whole interpreter)."""
    stop = (type, type(os), type(_reachable), type(len), type(Spy.step))
    seen, todo, out = set(), list(roots), []
    while todo:
        obj = todo.pop()
        if id(obj) in seen or isinstance(obj, stop):
            continue
        seen.add(id(obj))
        out.append(obj)
        todo.extend(gc.get_referents(obj))
    return out


@pytest.mark.parametrize("system", ["arm", "auv", "ur5"])
def test_a_controller_cannot_reach_the_plant_through_its_arguments(system):
    from flatloops.runner.case import run_case

    Spy.seen = []
    result = run_case(system, 3, duration=0.01, controller=Spy)
    reached = _reachable(Spy.seen)
    assert len(reached) > 20  # the walk went somewhere: setup, model, arrays, references
    forbidden = (MujocoPlant, mujoco.MjModel, mujoco.MjData)
    assert [type(o).__name__ for o in reached if isinstance(o, forbidden)] == []
    # the walk does find the plant when it is reachable: the case result holds it
    assert any(isinstance(o, MujocoPlant) for o in _reachable([result]))


class LoopedLoops(SuccessiveLoops):
    """A subclass that does not say its step takes columns: batched by the loop."""


def test_looped_batch_stacks_what_each_copy_returns():
    setups = [Setup.of("arm") for _ in range(3)]
    controllers = [LoopedLoops(s) for s in setups]
    rng = np.random.default_rng(1)
    x13, x46, p, v, a = (rng.normal(size=(3, 3)) for _ in range(5))
    batch = LoopedLoops.batch(controllers)
    assert isinstance(batch, LoopedBatch)
    out = batch.step(0.5, x13, x46, Reference(p, v, a))
    for i, c in enumerate(controllers):
        single = c.step(0.5, x13[i], x46[i], Reference(p[i], v[i], a[i]))
        np.testing.assert_array_equal(out.u[i], single.u)
        np.testing.assert_array_equal(out.x46_star[i], single.x46_star)
        assert out.lyapunov[i] == single.lyapunov


class BareArray(Controller):
    def step(self, t, x13, x46, ref):
        return -(x13 - ref.p) * 10.0 - x46


def test_a_bare_array_is_an_input_and_the_diagnostic_metrics_are_absent():
    from flatloops.runner.case import run_case

    m = run_case("arm", 1, duration=4.0, controller=BareArray).metrics
    assert m.status == "ok" and np.isfinite(m.rms_e13)
    assert (m.rms_e46, m.max_e46, m.final_V, m.V_floor, m.V_monotone, m.V_max_rise) == (None,) * 6


BAD = '''
import numpy as np
from flatloops.controllers import Controller, ControlOutput

NUMBER = 3

class NoStep:
    def __init__(self, setup):
        pass

class FailsToStart(Controller):
    def __init__(self, setup):
        raise ValueError("no gains for me")

class WrongShape(Controller):
    def step(self, t, x13, x46, ref):
        return np.zeros(2)

class RaisesLater(Controller):
    def step(self, t, x13, x46, ref):
        if t >= 0.25:
            raise ZeroDivisionError("it happens")
        return np.zeros(3)

class NotFinite(Controller):
    def step(self, t, x13, x46, ref):
        return np.full(3, np.nan) if t >= 0.1 else np.zeros(3)

class OnlyArm(Controller):
    systems = ("arm",)
    def step(self, t, x13, x46, ref):
        return np.zeros(3)

class TouchesThePlant(Controller):
    """Cheats: finds the plant in its caller's frames and pushes it."""
    def step(self, t, x13, x46, ref):
        import sys
        frame = sys._getframe(1)
        while frame is not None:
            plant = frame.f_locals.get("plant")
            if plant is not None and hasattr(plant, "data"):
                plant.data.qfrc_applied[:] = 1.0
                break
            frame = frame.f_back
        return np.zeros(len(x13))

class Random(Controller):
    def step(self, t, x13, x46, ref):
        return np.random.normal(size=len(x13))
'''


@pytest.fixture()
def bad_module(tmp_path) -> Path:
    (tmp_path / "badctrl.py").write_text(BAD)
    return tmp_path


ARG = "bench: error: argument --controller: "


@pytest.mark.parametrize("spec, code, message", [
    ("nosuchmodule:X", 2, ARG + "controller 'nosuchmodule:X': cannot import module "
                          "'nosuchmodule' (ModuleNotFoundError: No module named 'nosuchmodule')"),
    ("badctrl:Missing", 2, ARG + "controller 'badctrl:Missing': module 'badctrl' "
                           "has no attribute 'Missing'"),
    ("badctrl:NUMBER", 2, ARG + "controller 'badctrl:NUMBER' is a int, not a "
                          "controller; give a Controller subclass or a factory(setup)"),
    ("badctrl:NoStep", 2, ARG + "controller 'badctrl:NoStep' is the class NoStep, "
                          "which has no step(t, x13, x46, ref) method"),
    ("nonesuch", 2, ARG + "unknown controller 'nonesuch'; known: flatness, "
                    "backstepping, ctc, pd, flatness-i, flatness-dob, smc, adaptive, rigid-ctc, composite, "
                    "flat-ff-pd, mpc, learned, or module:attribute of "
                    "your own"),
    ("badctrl:FailsToStart", 2,
     "bench: error: controller 'badctrl:FailsToStart' failed to start: ValueError: no gains for me"),
    ("badctrl:WrongShape", 2,
     "bench: error: controller 'badctrl:WrongShape' returned an input of shape (2,); the system has 3 "
     "inputs, shape (3,)"),
    ("badctrl:RaisesLater", 3,
     "bench: run failed: controller failed at t = 0.2500 s: 'badctrl:RaisesLater' raised "
     "ZeroDivisionError: it happens"),
    ("badctrl:NotFinite", 3, "bench: run failed: run diverged at t = 0.1000 s: control input is not finite "
                             "(u = [nan nan nan])"),
    ("badctrl:OnlyArm", 2, None),
])
def test_controller_errors_are_one_line_with_their_exit_code(bad_module, spec, code, message):
    system = "auv" if spec.endswith("OnlyArm") else "arm"
    proc = run_bench(system, "--traj", "3", "--duration", "0.5", "--controller", spec, "--no-record",
                     cwd=bad_module)
    assert proc.returncode == code, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if not line.endswith("...")]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    if message is None:
        message = "bench: error: controller 'badctrl:OnlyArm' supports arm, not 'auv'"
    assert lines[0] == message


def test_in_the_suite_a_failing_controller_gives_failed_rows_and_the_others_run(bad_module):
    out = bad_module / "suite"
    proc = run_bench("suite", "--systems", "arm,auv", "--controllers", "flatness,badctrl:RaisesLater,"
                     "badctrl:WrongShape,badctrl:OnlyArm", "--scenarios", "nominal", "--trajs", "3",
                     "--duration", "0.5", "--jobs", "2", "--out", str(out), cwd=bad_module)
    assert proc.returncode == 0, proc.stderr
    assert "controller 'badctrl:OnlyArm' supports arm; its auv cases are left out" in proc.stderr
    rows = {(r["controller"], r["system"]): r for r in _rows(out / "results.jsonl")}
    assert len(rows) == 7
    assert rows[("flatness", "arm")]["status"] == rows[("flatness", "auv")]["status"] == "ok"
    late = rows[("badctrl:RaisesLater", "arm")]
    assert late["status"] == "failed" and "at t = 0.2500 s" in late["failure"]
    assert late["metrics"]["duration"] == 0.25  # the time of the failure, as its message says
    shape = rows[("badctrl:WrongShape", "auv")]
    assert shape["status"] == "error" and shape["metrics"] is None and "shape (2,)" in shape["failure"]
    assert "| badctrl:WrongShape |" in (out / "leaderboard.md").read_text()


def test_the_conformance_check_finds_what_is_wrong(bad_module, monkeypatch):
    monkeypatch.syspath_prepend(str(bad_module))
    assert check_controller("flatness", ["arm"]).ok
    touching = check_controller("badctrl:TouchesThePlant", ["arm"])
    assert touching.problems == ["arm: step changed the plant's MuJoCo data or model at t = 0.0000 s"]
    random = check_controller("badctrl:Random", ["auv"])
    assert random.problems == ["auv: not deterministic: two runs with seed 0 differ first at step 0"]
    shape = check_controller("badctrl:WrongShape", ["auv"])
    assert shape.problems == ["auv: u has shape (2,), needs (3,) at t = 0.0000 s"]
    late = check_controller("badctrl:RaisesLater", ["arm"])
    assert late.problems == ["arm: step raised ZeroDivisionError: it happens at t = 0.2500 s"]
    assert "1 problem(s)" in str(late)
    with pytest.raises(InvalidParameter, match="supports arm, not 'auv'"):
        check_controller("badctrl:OnlyArm", ["auv"])


def test_evaluate_refuses_bad_input_before_running():
    with pytest.raises(InvalidParameter, match="seeds must be"):
        evaluate("flatness", seeds=0)
    with pytest.raises(KeyError, match="unknown arm trajectory 9"):
        evaluate("flatness", trajectories=[9])
    with pytest.raises(KeyError, match="unknown scenario 'windy'"):
        evaluate("flatness", scenarios=["windy"])


def test_evaluate_gives_the_controller_its_parameters():
    from flatloops.runner.case import run_case
    from flatloops.util.io import finite_or_none

    (row,) = evaluate("flatness-i", trajectories=[3], duration=2.0, params={"k0": 2.5})
    assert row["params"] == {"k0": 2.5}
    assert row["metrics"] == finite_or_none(run_case("arm", 3, 2.0, controller="flatness-i",
                                                     params={"k0": 2.5}).metrics.as_dict())
    (default,) = evaluate("flatness-i", trajectories=[3], duration=2.0)
    assert default["metrics"] != row["metrics"] and "params" not in default
    with pytest.raises(InvalidParameter, match="no controller given has parameter 'k0'"):  # as the CLI
        evaluate("flatness", trajectories=[3], duration=2.0, params={"k0": 2.5})


def test_resolve_labels_a_factory_by_its_name_or_its_qualified_name():
    assert resolve(SuccessiveLoops).label == "flatness"
    assert resolve(BareArray).label == f"{__name__}:BareArray"
    assert resolve("ctc").label == "ctc"

    def factory(setup):
        return BareArray(setup)

    assert ControlOutput(np.zeros(3)).lyapunov is None
    assert resolve(factory).label.endswith(":test_resolve_labels_a_factory_by_its_name_or_its_qualified_name."
                                           "<locals>.factory")


def test_outside_estimator_runs_by_its_entry_point_and_passes_its_conformance_check(example_site, tmp_path):
    env = _env(example_site)
    run = subprocess.run([sys.executable, "-m", "bench", "arm", "--traj", "3", "--duration", "4",
                          "--scenario", "sensing", "--estimator", "alpha-beta", "--no-record"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "estimator alpha-beta" in run.stdout
    written = tmp_path / "runs" / "arm-traj3-flatness-sensing-d4s-est-alpha-beta.json"
    metrics = json.loads(written.read_text())
    assert metrics["settings"]["estimator"] == "alpha-beta" and metrics["metrics"]["est_rms_e46"] > 0
    bad = subprocess.run([sys.executable, "-m", "bench", "arm", "--traj", "3", "--scenario", "sensing",
                          "--estimator", "alpha-beta", "--estimator-param", "alpha=2", "--no-record"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "parameter alpha = 2 is not allowed: it must be in (0, 1]" in bad.stderr
    check = subprocess.run([sys.executable, "-m", "bench", "check-estimator", "alpha-beta", "--systems",
                            "arm"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert check.returncode == 0 and "all checks passed" in check.stdout, check.stdout + check.stderr
