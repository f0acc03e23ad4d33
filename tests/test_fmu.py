"""FMU controllers (``--controller fmu:PATH.fmu``): a C controller FMU built here from the example's
sources against the FMI headers FMPy ships, FMI 2.0 and 3.0, gives the rows of the same law in
Python, single and in a suite; pass-through and delay FMUs pin the timing convention; FMUs that
break the variable convention and bad parameters are refused in one line."""

from __future__ import annotations

import gc
import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import python_pd, run_bench, same_rows
from flatloops.controllers import Setup
from flatloops.errors import InvalidParameter
from flatloops.runner.evaluation import evaluate

pytest.importorskip("fmpy")
if shutil.which("cc") is None:
    pytest.skip("no C compiler (cc)", allow_module_level=True)

REPO = Path(__file__).parent.parent
_spec = importlib.util.spec_from_file_location("fmu_build", REPO / "examples" / "fmu-controller" / "build.py")
fmu_build = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fmu_build)


PythonPD = python_pd()


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    made = {}
    for fmi in (2, 3):
        for law in ("pd", "passthrough", "delay"):
            made[(law, fmi)] = str(fmu_build.build(folder / f"{law}{fmi}.fmu", fmi, law))
    made["missing"] = str(fmu_build.build(folder / "missing.fmu", 2, "pd", omit_output=True))
    made["extra"] = str(fmu_build.build(folder / "extra.fmu", 2, "pd", extra_input="torque_limit"))
    made["two"] = str(fmu_build.build(folder / "two.fmu", 2, "pd", n=2, entries=2, outputs=2))
    made["crash"] = str(fmu_build.build(folder / "crash.fmu", 2, "crash"))
    return made


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("system", ["arm", "auv"])
def test_a_c_fmu_gives_the_rows_of_the_same_law_in_python(fmus, fmi, system):
    params = {"kp": 20.0, "kd": 3.0} if system == "arm" else {"kp": 100.0, "kd": 40.0}
    mine = evaluate(f"fmu:{fmus[('pd', fmi)]}", system, trajectories=[1, 3], scenarios="nominal,noise",
                    duration=4.0, params=params)
    theirs = evaluate(PythonPD, system, trajectories=[1, 3], scenarios="nominal,noise", duration=4.0,
                      params=params)
    assert [r["controller"] for r in mine] == [f"fmu:{fmus[('pd', fmi)]}"] * 4
    for a, b in zip(mine, theirs, strict=True):
        same_rows(a, b)
    assert all(r["compute"]["steps"] == 4001 for r in mine)  # its compute time measured per step


def test_an_fmu_in_a_suite_gives_the_same_rows(fmus, tmp_path):
    path = fmus[("pd", 3)]
    proc = run_bench("suite", "--systems", "arm", "--controllers", f"fmu:{path}", "--trajs", "1-2",
                     "--scenarios", "nominal", "--duration", "3", "--param", "ff=0", "--jobs", "2",
                     "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    rows = [r for r in rows if r["controller"] == f"fmu:{path}"]
    theirs = evaluate(PythonPD, "arm", trajectories=[1, 2], duration=3.0, params={"ff": 0})
    assert len(rows) == 2
    for a, b in zip(sorted(rows, key=lambda r: r["trajectory"]), theirs, strict=True):
        same_rows(a, b)


def test_an_fmu_that_takes_its_process_down_costs_only_its_own_rows(fmus, tmp_path):
    proc = run_bench("suite", "--systems", "arm", "--controllers", f"fmu:{fmus['crash']},flatness", "--trajs",
                     "1-2", "--scenarios", "nominal", "--duration", "0.5", "--jobs", "2", "--out", "out",
                     cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr  # the suite's exit code when a run was lost; the others ran
    rows = [json.loads(line) for line in (tmp_path / "out" / "results.jsonl").read_text().splitlines()]
    status = sorted((r["controller"] == "flatness", r["trajectory"], r["status"]) for r in rows)
    assert status == [(False, 1, "crashed"), (False, 2, "crashed"), (True, 1, "ok"), (True, 2, "ok")]
    crashed = [r for r in rows if r["status"] == "crashed"]
    assert all("died at t = 0.0500 s" in r["failure"] and "SIGABRT" in r["failure"] for r in crashed)


def _steps(controller, k: int, period: float):
    """Step ``controller`` k times with x13 = (k, 10 k, 100 k): its outputs."""
    from flatloops.trajectories.base import Reference

    zero = np.zeros(3)
    return [controller.step(i * period, np.array([i, 10.0 * i, 100.0 * i]), zero, Reference(zero, zero, zero))
            for i in range(k)]


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_timing_convention_outputs_of_the_instant_then_a_step_over_the_period(fmus, fmi):
    from flatloops.controllers import resolve

    setup = Setup.of("arm")
    period = setup.system.control_period
    passthrough = resolve(f"fmu:{fmus[('passthrough', fmi)]}").build(setup)
    outputs = _steps(passthrough, 5, period)
    for i, u in enumerate(outputs):  # direct feedthrough: u(t_k) from the inputs of t_k
        np.testing.assert_array_equal(u, [i, 10.0 * i, 100.0 * i])
    delay = resolve(f"fmu:{fmus[('delay', fmi)]}").build(setup)
    outputs = _steps(delay, 5, period)
    np.testing.assert_array_equal(outputs[0], [0.0, 0.0, 0.0])  # its state before any step
    for i, u in enumerate(outputs[1:], start=1):  # a state doStep(t_(k-1), T) set: the instant before
        np.testing.assert_array_equal(u, [i - 1, 10.0 * (i - 1), 100.0 * (i - 1)])
    # the FMU refuses a doStep that does not start where the last one ended: t is the instant's
    from flatloops.trajectories.base import Reference

    zero = np.zeros(3)
    with pytest.raises(Exception, match="DoStep"):
        delay.step(7 * period, zero, zero, Reference(zero, zero, zero))


def test_instances_are_reused_from_run_to_run(fmus):
    from flatloops.controllers import fmu as fmu_module
    from flatloops.controllers import resolve

    spec = resolve(f"fmu:{fmus[('passthrough', 2)]}")
    folder = spec.factory.interface.folder
    made = []
    original = fmu_module._Instance.__init__

    def counting(self, interface):
        made.append(1)
        original(self, interface)

    fmu_module._Instance.__init__ = counting
    try:
        for _ in range(3):
            controller = spec.build(Setup.of("arm"))
            _steps(controller, 3, 0.001)
            del controller
            gc.collect()
        two = [spec.build(Setup.of("arm")) for _ in range(2)]  # two at once: two instances
        del two
        gc.collect()
    finally:
        fmu_module._Instance.__init__ = original
    assert len(made) <= 2 and len(fmu_module.INSTANCES[folder].free) >= 2
    # after a reset the delay's state is the start's again (checked through a new run)
    delay = resolve(f"fmu:{fmus[('delay', 2)]}")
    for _ in range(2):
        out = _steps(delay.build(Setup.of("arm")), 3, 0.001)
        np.testing.assert_array_equal(out[0], [0.0, 0.0, 0.0])
        gc.collect()


@pytest.mark.parametrize("which, message", [
    ("missing", "has outputs u[1]..u[2]; this system needs u[1]..u[3]"),
    ("extra", "has input 'torque_limit'; the inputs are x13[i], x46[i], p[i], v[i], a[i]"),
    ("two", "has outputs u[1]..u[2]; this system needs u[1]..u[3]"),
])
def test_an_fmu_outside_the_convention_is_refused_in_one_line(fmus, tmp_path, which, message):
    proc = run_bench("arm", "--traj", "1", "--duration", "0.1", "--controller", f"fmu:{fmus[which]}",
                     cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert message in proc.stderr, proc.stderr


@pytest.mark.parametrize("param, message", [
    ("gain=3", "has no parameter 'gain'; it takes: kp, kd, ff"),
    ("ff=0.5", "parameter ff = 0.5 is not allowed: it must be 0 or 1 (the FMU's Boolean)"),
    ("kp=fast", "parameter kp = 'fast' is not allowed: it must be a number"),
])
def test_a_bad_param_is_refused_against_the_model_description(fmus, tmp_path, param, message):
    proc = run_bench("arm", "--traj", "1", "--duration", "0.1", "--controller", f"fmu:{fmus[('pd', 2)]}",
                     "--param", param, cwd=tmp_path)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_a_missing_file_and_a_missing_fmpy_are_one_line(fmus, tmp_path):
    proc = run_bench("arm", "--traj", "1", "--controller", "fmu:nowhere.fmu", cwd=tmp_path)
    assert proc.returncode == 2 and "FMU 'nowhere.fmu' does not exist" in proc.stderr, proc.stderr
    blocker = tmp_path / "block"
    (blocker / "fmpy").mkdir(parents=True)
    (blocker / "fmpy" / "__init__.py").write_text("raise ImportError('no fmpy here')\n")
    import os

    env = dict(os.environ, PYTHONPATH=f"{blocker}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    proc = run_bench("arm", "--traj", "1", "--controller", f"fmu:{fmus[('pd', 2)]}", cwd=tmp_path, env=env)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().endswith('an FMU controller needs FMPy: pip install "flatloops[fmi]"')
    assert len(proc.stderr.strip().splitlines()) == 1


def test_check_controller_passes_an_fmu_and_checks_only_the_systems_it_fits(fmus, tmp_path):
    proc = run_bench("check-controller", f"fmu:{fmus[('pd', 3)]}", "--systems", "arm,auv", cwd=tmp_path,
                     timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from flatloops.controllers import resolve

    spec = resolve(f"fmu:{fmus[('pd', 2)]}")  # 3 outputs and 3-entry inputs: not the ROV's 8 thrusts
    assert [s for s in ("arm", "auv", "ur5", "rov") if spec.supports(s)] == ["arm", "auv"]


def test_direct_construction_checks_the_system(fmus):
    from flatloops.controllers import resolve

    with pytest.raises(InvalidParameter, match=r"this system needs u\[1\]..u\[8\]"):
        resolve(f"fmu:{fmus[('pd', 2)]}").build(Setup.of("rov"))
    assert sys.modules.get("fmpy") is not None


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_an_exported_flatness_fmu_gives_the_built_ins_rows(tmp_path, system):
    """python -m bench export-fmu writes flatness as an FMI 2.0 FMU (pythonfmu); loaded back with
    fmu: (each instance in a process of its own: the FMU can be instantiated once per process) it
    gives the built-in's rows."""
    pytest.importorskip("pythonfmu")
    pytest.importorskip("zmq")
    out = tmp_path / f"flatness-{system}.fmu"
    proc = run_bench("export-fmu", "--controller", "flatness", "--system", system, "--out", str(out),
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    import fmpy

    description = fmpy.read_model_description(str(out))
    assert description.fmiVersion == "2.0" and description.coSimulation.canBeInstantiatedOnlyOncePerProcess
    names = {v.name for v in description.modelVariables}
    assert {"x13[1]", "x46[3]", "p[1]", "v[2]", "a[3]", "u[1]", "u[3]"} <= names
    duration = 5.0 if system == "arm" else 17.0  # into the steady part
    mine = evaluate(f"fmu:{out}", system, trajectories=[1, 3], scenarios="nominal,noise", duration=duration)
    theirs = evaluate("flatness", system, trajectories=[1, 3], scenarios="nominal,noise", duration=duration)
    for a, b in zip(mine, theirs, strict=True):
        # an FMU gives the input alone: the metrics of the law's diagnostics (x46*, V) are absent
        absent = {k for k, v in a["metrics"].items() if v is None}
        assert absent == {"rms_e46", "max_e46", "final_V", "V_floor", "V_monotone", "V_max_rise"}, absent
        same_rows({**a, "metrics": {k: v for k, v in a["metrics"].items() if k not in absent}}, b)
        assert a["metrics"]["rms_e13"] == b["metrics"]["rms_e13"]  # bitwise: the same code computes u


def test_export_refuses_what_an_fmu_cannot_carry(tmp_path):
    pytest.importorskip("pythonfmu")
    proc = run_bench("export-fmu", "--controller", "mpc", "--system", "arm", "--out", "m.fmu", cwd=tmp_path)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "mpc cannot be exported: it plans on the whole reference" in proc.stderr


def test_the_other_tools_page_runs_as_written(tmp_path):
    """The first console block of docs/other-tools.md, line by line in a fresh folder (with the
    examples where the page has them): the FMU built, run, a process controller run, flatness
    exported and run back."""
    pytest.importorskip("pythonfmu")
    pytest.importorskip("zmq")
    import re
    import shlex
    import subprocess

    page = (REPO / "docs" / "other-tools.md").read_text()
    block = re.search(r"```console\n(.*?)```", page, re.S)[1]
    shutil.copytree(REPO / "examples", tmp_path / "examples")
    lines = [line for line in block.splitlines() if line.strip()]
    assert len(lines) == 5
    for line in lines:
        words = shlex.split(line)
        assert words[0] == "python"
        short = ["--duration", "1"] if "--traj" in words else []
        proc = subprocess.run([sys.executable, *words[1:], *short], cwd=tmp_path, capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, (line, proc.stderr)
    assert (tmp_path / "pd.fmu").is_file() and (tmp_path / "flatness-arm.fmu").is_file()


def test_an_fmus_parameter_is_swept_and_tuned(fmus, tmp_path):
    """The FMU's own parameters are a sweep's grid and a tuning's search space, as a class's are."""
    path = fmus[("pd", 2)]
    proc = run_bench("sweep", "--controllers", f"fmu:{path}", "--grid", "kp=5,20", "--duration", "4",
                     "--out", str(tmp_path / "s"), cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = [json.loads(line) for line in (tmp_path / "s" / "results.jsonl").read_text().splitlines()]
    assert sorted({r["point"]["kp"] for r in rows}) == [5.0, 20.0]
    mine = {r["point"]["kp"]: r for r in rows if r["trajectory"] == 3}
    for kp in (5.0, 20.0):
        same_rows(mine[kp], evaluate(PythonPD, "arm", trajectories=[3], duration=4.0, params={"kp": kp})[0])
    pytest.importorskip("cma")
    proc = run_bench("tune", "--system", "arm", "--controller", f"fmu:{path}", "--params", "kp,kd",
                     "--start", "kp=10,kd=2", "--trajs", "2,3", "--holdout-trajs", "4", "--duration", "3.5",
                     "--generations", "2", "--popsize", "4", "--out", str(tmp_path / "t"), cwd=tmp_path,
                     timeout=300)
    assert proc.returncode == 0, proc.stderr
