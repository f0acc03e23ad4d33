"""The command line as a user meets it: outputs, recordings, errors, interruptions."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from conftest import run_bench
from flatloops.runner.case import run_case
from flatloops.util.io import finite_or_none


def read_series(path) -> dict[str, np.ndarray]:
    """Every scalar series of an .rrd file: {entity path: (N, k) values}, with 'entity@t' times."""
    out: dict[str, list] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            out.setdefault(chunk.entity_path, []).extend(batch.column("Scalars:scalars").to_pylist())
            ns = batch.column("sim_time").cast(pa.int64()).to_numpy()
            out.setdefault(chunk.entity_path + "@t", []).extend(ns * 1e-9)
    return {k: np.array(v, dtype=float) for k, v in out.items()}


def table(stdout: str) -> dict[str, str]:
    rows = {}
    for line in stdout.splitlines():
        if line.startswith("  "):
            label, _, value = line.strip().rpartition("  ")
            rows[label.split(" ")[0]] = value.strip()
    return rows


@pytest.fixture(scope="module")
def traj3(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    proc = run_bench("arm", "--traj", "3", cwd=folder)
    return folder, proc


def test_traj3_writes_a_verified_recording_and_json(traj3):
    folder, proc = traj3
    assert proc.returncode == 0, proc.stderr
    rrd, js = folder / "runs" / "arm-traj3.rrd", folder / "runs" / "arm-traj3.json"
    assert rrd.is_file() and js.is_file()
    verify = subprocess.run([sys.executable, "-m", "rerun", "rrd", "verify", str(rrd)],
                            capture_output=True, text=True)
    if verify.returncode != 0 and "No module named" in verify.stderr:
        verify = subprocess.run(["rerun", "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr


def test_recording_holds_the_values_of_the_run(traj3):
    folder, _ = traj3
    series = read_series(folder / "runs" / "arm-traj3.rrd")
    run = run_case("arm", 3).run  # deterministic: the same run in this process
    np.testing.assert_allclose(series["/arm/state/x1@t"], run.t, atol=1e-12, rtol=0)
    np.testing.assert_array_equal(series["/arm/state/x2"],
                                  np.column_stack([run.x13[:, 1], run.x13_ref[:, 1]]))
    np.testing.assert_array_equal(series["/arm/state/x6"],
                                  np.column_stack([run.x46[:, 2], run.x46_star[:, 2]]))
    np.testing.assert_array_equal(series["/arm/input/u1"][:, 0], run.u[:, 0])
    np.testing.assert_array_equal(series["/arm/lyapunov/V"][:, 0], run.lyapunov)
    np.testing.assert_array_equal(series["/arm/error/e13"], run.e13)


def test_recording_carries_the_blueprint_and_the_arm(traj3):
    folder, _ = traj3
    reader = rr.chunk.RrdReader(str(folder / "runs" / "arm-traj3.rrd"))
    assert [s.application_id for s in reader.blueprints()] == ["flatloops"]
    blueprint_text = " ".join(
        str(col.to_pylist())
        for chunk in reader.stream(store=reader.blueprints()[0])
        for col in chunk.to_record_batch().columns
        if not pa.types.is_temporal(col.type))
    for origin in ["/arm/state/x1", "/arm/state/x6", "/arm/input/u3", "/arm/lyapunov", "/arm/scene",
                   "/arm/plane"]:
        assert origin in blueprint_text
    entities = {c.entity_path for c in reader.stream()}
    assert {"/arm/scene/body", "/arm/scene/path", "/arm/scene/reference", "/arm/plane/xy/body",
            "/arm/plane/xy/path", "/arm/plane/xy/reference", "/arm/summary"} <= entities


def test_json_numbers_equal_the_printed_table(traj3):
    folder, proc = traj3
    data = json.loads((folder / "runs" / "arm-traj3.json").read_text())
    rows, m = table(proc.stdout), data["metrics"]
    for key in ["rms_e13", "max_e13", "rms_e46", "max_e46", "settling_time", "effort", "final_V",
                "V_floor", "V_max_rise"]:
        assert rows[key] == f"{m[key]:.6g}", key
    for i, peak in enumerate(m["peak_u"]):
        assert rows[f"peak_u{i + 1}"] == f"{peak:.6g}"
    assert rows["V_monotone"] == ("yes" if m["V_monotone"] else "no")
    assert data["status"] == "ok" and data["trajectory"] == 3
    assert data["settings"]["rate"] == 1000 and data["settings"]["integrator"] == "RK4"


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_list_shows_eight_purposes(tmp_path, system):
    proc = run_bench(system, "--list", cwd=tmp_path)
    assert proc.returncode == 0
    lines = [line for line in proc.stdout.splitlines() if line.startswith("  ")]
    assert [line.split()[0] for line in lines] == [str(n) for n in range(1, 9)]


def test_top_level_list_shows_systems_commands_controllers_and_scenarios(tmp_path):
    top = run_bench("--list", cwd=tmp_path)
    assert top.returncode == 0
    blocks = top.stdout.split("\n\n")
    assert [line.split()[0] for line in blocks[0].splitlines()] == [
        "arm", "auv", "ur5", "panda", "flexarm", "flexarm-stiff", "rov", "suite", "sweep", "tune", "learn",
        "plot", "perf", "table", "convergence", "compare", "claims", "figures", "export-fmu",
        "check-controller", "check-estimator", "check-thresholds"]
    for name in ["flatness", "backstepping", "ctc", "pd", "nominal", "mismatch", "noise", "disturbance",
                 "saturation", "slow", "failure", "sensing", "truth", "joint-kf", "flat-kf", "ekf"]:
        assert f"\n  {name} " in blocks[1]


def test_a_controller_and_scenario_case_is_named_and_recorded_as_such(tmp_path):
    proc = run_bench("arm", "--traj", "3", "--duration", "2", "--controller", "backstepping",
                     "--scenario", "mismatch+noise", "--seed", "4", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "controller backstepping, scenario mismatch+noise, seed 4" in proc.stdout
    stem = tmp_path / "runs" / "arm-traj3-backstepping-mismatch+noise-seed4-d2s"  # settings in the name
    data = json.loads(stem.with_suffix(".json").read_text())
    assert data["settings"]["controller"] == "backstepping"
    assert data["settings"]["scenarios"] == ["mismatch", "noise"] and data["settings"]["seed"] == 4
    expected = run_case("arm", 3, duration=2.0, controller="backstepping", scenarios=("mismatch", "noise"),
                        seed=4).metrics.as_dict()
    assert data["metrics"] == finite_or_none(expected)  # the JSON writes inf as null
    assert stem.with_suffix(".rrd").is_file()


def test_check_works_for_the_ci_matrix_and_refuses_cases_without_thresholds(tmp_path):
    ok = run_bench("arm", "--traj", "3", "--controller", "pd", "--scenario", "slow", "--check",
                   "--no-record", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    missing = run_bench("arm", "--traj", "1", "--controller", "pd", "--check", "--no-record", cwd=tmp_path)
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines()[-1] == \
        "bench: error: no CI thresholds for arm trajectory 1, pd, nominal, 10 s"


def test_auv_run_records_the_xy_path_and_hull(tmp_path):
    proc = run_bench("auv", "--traj", "3", "--duration", "5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    path = tmp_path / "runs" / "auv-traj3-d5s.rrd"
    reader = rr.chunk.RrdReader(str(path))
    entities = {c.entity_path for c in reader.stream()}
    assert {"/auv/plane/xy/path", "/auv/plane/xy/reference", "/auv/plane/xy/body", "/auv/scene/body",
            "/auv/state/x6", "/auv/input/u3"} <= entities
    series = read_series(path)
    run = run_case("auv", 3, duration=5.0).run
    np.testing.assert_array_equal(series["/auv/state/x3"][:, 0], run.x13[:, 2])  # heading psi
    np.testing.assert_array_equal(series["/auv/input/u2"][:, 0], run.u[:, 1])  # sway thrust


@pytest.mark.ci  # a benchmark's run: .ci/run runs it, not the quick command
def test_perf_prints_its_figures(tmp_path):
    # one system of each kind of path: the rigid arm (Pinocchio), the AUV (its C callback), the
    # elastic arm (the compiled jets), the ROV (eight thrusters); UR5 and Panda run the arm's
    proc = run_bench("perf", "--duration", "0.2", "--repeat", "1", "--systems", "arm,auv,flexarm,rov",
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("[perf: measuring") == 4
    for fragment in ["mj_step (bare physics, RK4)", "hydrodynamics callback (per physics step)",
                     "whole loop (simulate)", "loop / (mj_step + model call)", "real-time factor",
                     "each built-in controller's step", "mujoco.rollout floor (64 copies, 2 threads)",
                     "batched path (64 copies, 1 thread)", "batched path (64 copies, 2 threads)",
                     "of which physics (the batch stepped, no law)"]:
        assert proc.stdout.count(fragment) == 4
    assert "the same law with the NumPy RNEA jets" in proc.stdout  # the elastic arm's own line
    assert "real loop: each plant's step over the nominal one" in proc.stdout
    for line in ("  arm: mj_step", "  flexarm: mj_step", "  auv: mj_step", "  rov: mj_step"):
        assert line in proc.stdout
    assert proc.stdout.count("friction ") >= 2 and proc.stdout.count("actuators: stage") == 4
    assert "longer studies:" in proc.stdout


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_perf_memory_sampler_counts_a_grandchild_it_found_once(tmp_path):
    """perf's memory figure: a grandchild holding 200 MB (started under a shell) is counted, from
    a tree found once and re-read on each sample, and is gone from the sum once it ends."""
    from bench.perf import _descendants, _TreeMemory

    ready, script = tmp_path / "ready", tmp_path / "hold.py"
    script.write_text("import numpy, pathlib, sys, time\na = numpy.ones(25 * 2**20)  # 200 MB, touched\n"
                      "pathlib.Path(sys.argv[1]).touch()\ntime.sleep(30)\n")
    shell = subprocess.Popen(["sh", "-c", f'"{sys.executable}" "{script}" "{ready}"; true'])
    try:
        for _ in range(600):
            if ready.exists():
                break
            time.sleep(0.05)
        memory = _TreeMemory(shell.pid, rescan=1e9)  # the tree as found now, never again
        first = memory.sample()
        assert 200 * 2**20 < first < 400 * 2**20
        assert abs(memory.sample() - first) < 20 * 2**20
    finally:
        for pid in _descendants(shell.pid)[1:]:
            os.kill(pid, signal.SIGKILL)
        shell.wait(timeout=10)
    assert memory.sample() == 0  # both ended


@pytest.mark.ci  # a benchmark's run: .ci/run runs it, not the quick command
def test_perf_measures_a_suite_its_steps_per_second_and_memory(tmp_path):
    from bench.perf import measure_suite

    matrix = "--systems arm --controllers flatness --scenarios nominal,slow --trajs 1-2 --duration 1.5"
    figures = measure_suite(2, matrix.split())
    assert figures["runs"] == 4
    assert figures["control_steps"] == 2 * 1501 + 2 * 151  # 1 kHz, and slow's 100 Hz
    assert figures["physics_steps"] == 4 * 1500  # 1 ms each
    assert figures["physics_steps_by_system"] == {"arm": 4 * 1500}
    assert 50 * 2**20 < figures["peak_memory"] < 2 * 2**30 and figures["wall"] > 0
    sweep = "--systems arm --grid rate=1000,100 --grid payload_mass=0,0.1 --duration 1.5"
    figures = measure_suite(2, sweep.split(), "sweep")  # the sweeps' batched path, its steps from its points
    assert figures["runs"] == 4
    assert figures["control_steps"] == 2 * 1501 + 2 * 151
    assert figures["physics_steps_by_system"] == {"arm": 4 * 1500}
    payload = ("arm", (("payload_mass", True),))  # the plants with a payload body, apart
    bare = ("arm", (("payload_mass", False),))  # 0 kg: no body
    assert figures["physics_steps_by_plant"] == {bare: 2 * 1500, payload: 2 * 1500}
    assert figures["plant_options"][payload] == {"payload_mass": 0.1}
    proc = run_bench("perf", "--systems", "arm", "--duration", "0.1", "--repeat", "1", "--suite",
                     "--suite-args", matrix, "--sweep", sweep, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for fragment in ["wall time [s]", "physics steps per second [millions]",
                     "peak memory of the run and its workers [MB]",
                     "physics floor: the rollout of these steps [s]", "wall / floor"]:
        assert proc.stdout.count(fragment) == 2, fragment  # the suite's, then the sweep's
    assert proc.stdout.index("suite (") < proc.stdout.index("sweep (")


def test_the_floor_on_the_runs_own_plants_costs_each_kind_as_its_plant_steps(monkeypatch):
    """The floor on the runs' own plants counts each kind's steps at its own rollout cost (a
    plant built with the kind's options), before the run through the kind's cost relative to its
    system's nominal plant."""
    from bench import perf

    built = []

    def cost(name, repeat, steps=2000, threads=2, options=None):  # a cost per step [s], from the plant
        built.append((name, options))
        with perf.SYSTEMS.get(name).plant(**(options or {})) as plant:
            return 1e-6 * plant.model.nbody  # the payload is a body more
    monkeypatch.setattr(perf, "_system_floor", cost)
    payload = ("arm", (("payload_mass", True),))
    steps = {("arm", ()): 1000, payload: 3000, ("auv", ()): 2000}
    options = {("arm", ()): {}, payload: {"payload_mass": 0.3}, ("auv", ()): {}}
    [before, later], after = perf.own_plants_floor(steps, options, [{"arm": 8e-6, "auv": 1e-6},
                                                                    {"arm": 4e-6, "auv": 3e-6}], 1)
    assert built.count(("arm", {"payload_mass": 0.3})) == 3 == built.count(("auv", None))  # 2 x 1 + 1 rounds
    arm, loaded, auv = 4e-6, 5e-6, 2e-6  # nbody: world, 3 links (and the payload); world, vehicle
    assert after == pytest.approx(1000 * arm + 3000 * loaded + 2000 * auv)
    assert before == pytest.approx(1000 * 8e-6 + 3000 * 8e-6 * loaded / arm + 2000 * 1e-6)
    assert later == pytest.approx(1000 * 4e-6 + 3000 * 4e-6 * loaded / arm + 2000 * 3e-6)  # during the run


def test_the_floor_over_a_run_is_the_mean_of_its_moments():
    from bench.perf import run_mean

    assert run_mean([0.0, 10.0], [1.0, 3.0]) == pytest.approx(2.0)  # a steady drift: its midpoint
    # 1 for the first 10 s, 2 from 12 s to the end (30 s): (10 + 3 + 36) / 30
    assert run_mean([0.0, 10.0, 12.0, 30.0], [1.0, 1.0, 2.0, 2.0]) == pytest.approx(49.0 / 30.0)
    with pytest.raises(ValueError, match="two or more samples"):
        run_mean([0.0], [1.0])


@pytest.mark.ci  # a benchmark's run: .ci/run runs it
def test_perf_stops_the_run_to_sample_its_floor_and_leaves_the_stops_out(monkeypatch):
    """Every ``every`` seconds the run's processes are stopped (all of them: the command and its
    workers) while the sample is taken, and its wall time leaves the stops out."""
    from bench.perf import measure_suite

    if not hasattr(signal, "SIGSTOP"):
        pytest.skip("no SIGSTOP on this platform")
    started, states = [], []
    real_popen = subprocess.Popen

    def popen(*args, **kwargs):  # the run's process: its group is the run's processes
        started.append(real_popen(*args, **kwargs))
        return started[-1]

    def sample():
        time.sleep(0.4)  # the run must not move meanwhile
        group = []
        for entry in os.listdir("/proc"):
            try:
                if entry.isdigit() and os.getpgid(int(entry)) == started[0].pid:
                    group.append(open(f"/proc/{entry}/stat").read().rsplit(")", 1)[1].split()[0])
            except OSError:
                continue
        states.append(group)
        return {"arm": 1.0}

    monkeypatch.setattr(subprocess, "Popen", popen)
    # long enough for two samples on a fast machine too (8 runs of 3 s took under 1 s of run time)
    matrix = "--systems arm --controllers flatness,ctc --scenarios nominal,slow --trajs 1-8 --duration 6"
    begun = time.perf_counter()
    figures = measure_suite(2, matrix.split(), sample=sample, every=0.5)
    elapsed = time.perf_counter() - begun
    assert len(figures["floor_samples"]) >= 2 and len(states) == len(figures["floor_samples"])
    # every process of the run stopped ("T"), or already ended and not yet reaped by its stopped
    # parent ("Z": a worker that finished its last task just before the stop): none runs ("R"),
    # sleeps ("S") or waits on the disk ("D") meanwhile
    assert all("T" in group and set(group) <= {"T", "Z"} for group in states), states
    assert figures["paused"] >= 0.4 * len(states)
    assert figures["wall"] < elapsed - figures["paused"] + 0.5
    times = [t for t, _ in figures["floor_samples"]]
    assert all(b - a >= 0.5 for a, b in zip(times, times[1:], strict=False))


def test_physics_floor_is_each_systems_steps_at_its_rollout_cost():
    from bench.perf import physics_floor

    floors = {"arm": 2e-6}
    assert physics_floor({"arm": 1000}, floors, 1) == pytest.approx(2e-3)
    both = physics_floor({"arm": 1000, "auv": 3000}, floors, 1)  # the AUV's cost measured now
    assert 1e-7 < floors["auv"] < 1e-4  # a MuJoCo step of a 4-joint body: microseconds
    assert both == pytest.approx(2e-3 + 3000 * floors["auv"])


def test_help_explains_options_with_units_and_defaults(tmp_path):
    proc = run_bench("arm", "--help", cwd=tmp_path)
    assert proc.returncode == 0
    text = " ".join(proc.stdout.split())
    for fragment in ["--duration S simulated time [s] (default: 10)", "control rate [Hz]",
                     "(default: 1000)", "[1/s]", "(default: 5,5,5)", "(default: 20,20,20)", "--check",
                     "--no-record", "--json PATH", "--out PATH"]:
        assert fragment in text


BAD_INPUT = [
    (["arm", "--traj", "3", "--controller", "smc", "--param", "boundary_layer=0"],
     "bench: error: parameter boundary_layer = 0 rad/s or m/s is not allowed: it must be > 0 and finite"),
    (["arm", "--traj", "3", "--controller", "smc", "--param", "switching_gain=-1"],
     "bench: error: parameter switching_gain = -1 rad/s^2 or m/s^2 is not allowed: it must be > 0 "
     "and finite"),
    (["arm", "--traj", "3", "--controller", "flatness-i", "--param", "k0=0"],
     "bench: error: parameter k0 = 0 1/s is not allowed: it must be > 0 and finite"),
    (["arm", "--traj", "3", "--controller", "flatness-dob", "--param", "bandwidth=3200"],
     "bench: error: parameter bandwidth = 3200 rad/s is not allowed: it must be > 0 and below the Nyquist "
     "rate pi/T = 3142 rad/s of the control period"),
    (["arm", "--traj", "3", "--controller", "flatness-dob", "--scenario", "slow", "--param", "bandwidth=400"],
     "bench: error: parameter bandwidth = 400 rad/s is not allowed: it must be > 0 and below the Nyquist "
     "rate pi/T = 314.2 rad/s of the control period"),
    (["arm", "--traj", "3", "--controller", "adaptive", "--param", "adaptation_gain=nan"],
     "bench: error: parameter adaptation_gain = nan (as theta) / (N m rad) is not allowed: it must be > 0 "
     "and finite"),
    (["arm", "--traj", "3", "--controller", "flatness", "--param", "k0=1"],
     "bench: error: controller 'flatness' has no parameter 'k0'; it takes: allocation"),
    (["arm", "--traj", "3", "--controller", "smc", "--param", "k0=1"],
     "bench: error: controller 'smc' has no parameter 'k0'; it takes: boundary_layer, switching_gain, "
     "allocation"),
    (["arm", "--traj", "3", "--param", "k0"],
     "bench: error: argument --param: 'k0' is not NAME=VALUE (e.g. boundary_layer=0.1)"),
    (["arm", "--traj", "3", "--controller", "smc", "--param", "boundary_layer=x"],
     "bench: error: parameter boundary_layer = 'x' is not allowed: it must be a number [rad/s or m/s]"),
    (["arm", "--traj", "3", "--param", "k0="],
     "bench: error: argument --param: 'k0=' gives no value (e.g. boundary_layer=0.1)"),
    (["arm", "--traj", "3", "--param", "k0=1,k0=2"],
     "bench: error: argument --param: 'k0=1,k0=2' sets parameter 'k0' twice; give each once"),
    (["auv", "--traj", "3", "--controller", "adaptive"],
     "bench: error: controller 'adaptive' supports arm, ur5, panda, not 'auv'"),
    (["arm", "--traj", "0"], "bench: error: --traj 0 does not exist; arm has trajectories 1-8"),
    (["arm", "--traj", "9"], "bench: error: --traj 9 does not exist; arm has trajectories 1-8"),
    (["arm", "--traj", "x"], "bench: error: --traj 'x' is not a whole number; arm has trajectories 1-8"),
    (["arm"], "bench: error: --traj is required; arm has trajectories 1-8"),
    (["robot", "--traj", "3"],
     "bench: error: unknown system or command 'robot'; known: arm, auv, ur5, panda, flexarm, "
     "flexarm-stiff, rov, suite, sweep, tune, learn, plot, perf, table, convergence, compare, "
     "claims, figures, export-fmu, check-controller, check-estimator, check-thresholds"),
    (["arm", "--traj", "3", "--rate", "0"],
     "bench: error: argument --rate: 0 is not allowed; the control rate must be > 0 [Hz]"),
    (["arm", "--traj", "3", "--duration", "-1"],
     "bench: error: argument --duration: -1 is not allowed; the duration must be > 0 [s]"),
    (["arm", "--traj", "3", "--k1", "5,-1,5"],
     "bench: error: argument --k1: '5,-1,5': entry -1 is not allowed; every gain must be > 0"),
    (["arm", "--traj", "3", "--k2", "0"],
     "bench: error: argument --k2: '0': entry 0 is not allowed; every gain must be > 0"),
    (["arm", "--traj", "3", "--k1", "5,5"],
     "bench: error: --k1 has 2 entries; arm needs 3 (one per axis) or 1"),
    (["arm", "--traj", "3", "--k2", "a,b,c"],
     "bench: error: argument --k2: 'a,b,c' is not a comma-separated list of numbers (e.g. 5,5,5 or 5)"),
    (["arm", "--traj", "3", "--bogus"], "bench: error: unrecognized arguments: --bogus"),
    (["auv", "--traj", "9"], "bench: error: --traj 9 does not exist; auv has trajectories 1-8"),
    (["arm", "--traj", "3", "--controller", "lqr"],
     "bench: error: argument --controller: unknown controller 'lqr'; known: flatness, backstepping, ctc, pd, "
     "flatness-i, flatness-dob, smc, adaptive, rigid-ctc, composite, flat-ff-pd, mpc, learned, "
     "or module:attribute of your own"),
    (["arm", "--traj", "3", "--scenario", "nominal+wind"],
     "bench: error: argument --scenario: unknown scenario 'wind'; known: nominal, mismatch, noise, "
     "disturbance, saturation, bias, slow, failure, friction, actuators, real, sensing"),
    (["arm", "--traj", "3", "--seed", "-1"],
     "bench: error: argument --seed: -1 is not allowed; --seed takes 0 or more"),
    (["auv", "--traj", "2", "--k2", "1,2"],
     "bench: error: --k2 has 2 entries; auv needs 3 (one per axis) or 1"),
    (["auv", "--traj", "2", "--duration", "0"],
     "bench: error: argument --duration: 0 is not allowed; the duration must be > 0 [s]"),
    (["perf", "--repeat", "0"],
     "bench: error: argument --repeat: 0 is not allowed; --repeat takes 1 or more"),
    (["table", "--systems", "arm,boat"],
     "bench: error: argument --systems: unknown system 'boat'; known: arm, auv, ur5, panda, "
     "flexarm, flexarm-stiff, rov"),
]


@pytest.mark.parametrize("argv, message", BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_2(tmp_path, argv, message):
    proc = run_bench(*argv, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == message
    assert "Traceback" not in proc.stderr and not (tmp_path / "runs").exists()


def test_unwritable_output_folder_is_refused(tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    proc = run_bench("arm", "--traj", "3", "--out", str(blocker / "x.rrd"), cwd=tmp_path)
    assert proc.returncode == 2
    line = proc.stderr.strip()
    assert line.startswith(f"bench: error: --out '{blocker / 'x.rrd'}': cannot write in folder '{blocker}'")
    assert "\n" not in line and "Traceback" not in proc.stderr


def test_check_exits_1_when_a_threshold_is_exceeded(tmp_path):
    ok = run_bench("arm", "--traj", "2", "--no-record", "--check", cwd=tmp_path)
    assert ok.returncode == 0 and "within their CI thresholds" in ok.stdout
    slow = run_bench("arm", "--traj", "2", "--no-record", "--check", "--k1", "2", cwd=tmp_path)
    assert slow.returncode == 1
    assert "check FAILED: arm trajectory 2: settling_time" in slow.stderr


def test_a_diverging_run_says_when_and_why_and_keeps_its_recording(tmp_path):
    proc = run_bench("arm", "--traj", "1", "--k2", "5000", "--rate", "100", cwd=tmp_path)
    assert proc.returncode == 3
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("bench: run failed: run diverged at t = 0.0")
    assert "unstable physics" in last
    series = read_series(tmp_path / "runs" / "arm-traj1-100hz-k2_5000.rrd")
    assert 2 <= len(series["/arm/lyapunov/V"]) < 10
    data = json.loads((tmp_path / "runs" / "arm-traj1-100hz-k2_5000.json").read_text())
    assert data["status"] == "diverged" and data["failure"].startswith("run diverged at t = ")


def test_ctrl_c_keeps_a_readable_recording_and_no_half_json(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "bench", "arm", "--traj", "3", "--duration", "600"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "simulating" in proc.stderr.readline()
    time.sleep(1.5)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted at t = " in err and "Traceback" not in err
    series = read_series(tmp_path / "runs" / "arm-traj3-d600s.rrd")
    n = len(series["/arm/lyapunov/V"])
    assert 100 < n < 600_000
    data = json.loads((tmp_path / "runs" / "arm-traj3-d600s.json").read_text())  # whole
    assert data["status"] == "interrupted"
    assert data["metrics"]["duration"] == pytest.approx(series["/arm/lyapunov/V@t"][-1])
    assert not list((tmp_path / "runs").glob(".*tmp"))
