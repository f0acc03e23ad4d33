"""Sweeps: a point's row is the run it names (the named scenario where the magnitudes are one),
resumable, refused when malformed, on Ray as locally; the report's tables come from the rows."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_bench
from flatloops.runner.case import run_case
from flatloops.runner.sweeps import grid_points, random_points, run_point
from flatloops.util.compute_time import without_timing
from flatloops.util.io import finite_or_none


def _case(point, controller="flatness", system="arm", trajectory=3, seed=0):
    return {"system": system, "controller": controller, "scenario": "sweep", "trajectory": trajectory,
            "seed": seed, "point": point}


@pytest.mark.parametrize("point, scenario", [
    ({"bias": 1.0}, "bias"),
    ({"noise": 1.0}, "noise"),
    ({"rate": 100.0, "delay": 1.0}, "slow"),
    ({"noise": 0.0, "bias": 0.0}, "nominal"),
    ({"friction": 1.0}, "friction"),
    ({"friction": 0.0}, "nominal"),
    ({"voltage": 16.0}, "actuators"),
    ({"thruster_lag": 0.03}, "actuators"),
])
def test_a_point_at_a_scenarios_magnitude_is_that_scenario_bitwise(point, scenario):
    system = "auv" if {"voltage", "thruster_lag"} & set(point) else "arm"
    row = run_point(_case(point, seed=1, system=system), duration=3.0)
    named = run_case(system, 3, 3.0, scenarios=(scenario,), seed=1)
    assert row["status"] == "ok" and row["metrics"] == finite_or_none(named.metrics.as_dict())


def test_the_friction_magnitude_scales_the_documented_levels():
    from flatloops.scenarios import FRICTION

    row = run_point(_case({"friction": 2.0}, system="panda"), duration=4.0)
    named = run_case("panda", 3, 4.0, scenarios=("friction",))
    assert row["metrics"]["rms_e13"] > 1.1 * named.metrics.rms_e13  # twice the friction: more error
    assert FRICTION["panda"].scaled(2.0).phi1[3] == 2 * 1.2794


def test_a_points_gains_are_the_runs_gains():
    row = run_point(_case({"k1": 2.0, "k2": 10.0}, controller="flatness-i"), duration=3.0)
    direct = run_case("arm", 3, 3.0, k1=2.0, k2=10.0, controller="flatness-i")
    assert row["metrics"] == finite_or_none(direct.metrics.as_dict())


def test_a_points_parameters_and_the_fixed_ones_are_the_runs_parameters():
    """A swept parameter (a point's name that is neither gain nor magnitude) and one held fixed
    (the case's ``params``) reach the controller as ``run_case(params=...)`` gives them."""
    row = run_point(dict(_case({"bandwidth": 30.0}, controller="flatness-dob")), duration=3.0)
    direct = run_case("arm", 3, 3.0, controller="flatness-dob", params={"bandwidth": 30.0})
    default = run_case("arm", 3, 3.0, controller="flatness-dob")
    assert row["metrics"] == finite_or_none(direct.metrics.as_dict())
    assert row["metrics"] != finite_or_none(default.metrics.as_dict())  # the parameter acted
    fixed = dict(_case({"k1": 4.0}, controller="smc"), params={"boundary_layer": 0.01})
    both = run_case("arm", 3, 3.0, k1=4.0, controller="smc", params={"boundary_layer": 0.01})
    assert run_point(fixed, duration=3.0)["metrics"] == finite_or_none(both.metrics.as_dict())


def test_a_batched_parameter_sweep_is_the_one_run_rows(monkeypatch):
    """Copies with different parameter values step in one batch (the values stacked as columns)
    and give the rows of the runs one by one."""
    from flatloops.runner import batch_rows
    from flatloops.runner.sweeps import run_points, sweep_cases

    batches = []
    simulate = batch_rows._simulate
    monkeypatch.setattr(batch_rows, "_simulate", lambda members, *a: batches.append(len(members))
                        or simulate(members, *a))
    points = grid_points({"boundary_layer": [0.002, 0.01, 0.05, 0.2]})
    cases = sweep_cases(["arm", "auv"], ["smc"], points, [3], 1, {"switching_gain": 4.0})
    batched = run_points(cases, duration=2.0)
    assert batches == [4, 4]  # per system, every value in one batch
    for case, row in zip(cases, batched, strict=True):
        alone = run_point(case, duration=2.0)
        assert without_timing(row) == without_timing(alone)
    assert len({row["metrics"]["effort"] for row in batched}) == 8  # every value a different run


def test_a_parameter_sweep_reports_its_unit(tmp_path):
    proc = run_bench("sweep", "--controllers", "flatness-dob", "--grid", "bandwidth=5,40", "--duration", "2",
                     "--out", str(tmp_path / "s"), cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = (tmp_path / "s" / "sweep.md").read_text()
    assert "#### median rms e13 against bandwidth [rad/s]" in report
    assert report.count("Made with flatloops ") == 1  # what made its rows, once
    assert "| arm | flatness-dob | " in report


def test_payload_and_current_reach_the_plant():
    light, heavy = (run_point(_case({"payload_mass": m}), duration=3.0) for m in (0.0, 0.3))
    assert heavy["metrics"]["rms_e13"] > 100 * light["metrics"]["rms_e13"]
    calm, current = (run_point(_case({"current": c}, system="auv"), duration=20.0) for c in (0.0, 0.2))
    assert current["metrics"]["rms_e13"] > 100 * calm["metrics"]["rms_e13"]


def test_grid_and_random_points():
    assert grid_points({"k1": [1.0, 2.0], "noise": [0.0, 1.0, 2.0]}) == [
        {"k1": a, "noise": b} for a in (1.0, 2.0) for b in (0.0, 1.0, 2.0)]
    points = random_points({"k1": (1.0, 10.0), "delay": (0.0, 3.0)}, 50, seed=3)
    assert points == random_points({"k1": (1.0, 10.0), "delay": (0.0, 3.0)}, 50, seed=3)  # seeded
    assert all(1 <= p["k1"] <= 10 and p["delay"] in (0, 1, 2, 3) for p in points)
    assert len({p["k1"] for p in points}) == 50


BAD = [
    (["--grid", "wind=1"], "'wind' cannot be swept; known: k1, k2, k3, k4, payload_mass"),
    (["--grid", "k1=1", "--grid", "k1=2"], "--grid names 'k1' twice; give each once"),
    (["--grid", "k1=1,1"], "gives a value twice"),
    (["--grid", "k1=0"], "gain k1 = 0 is not allowed: gains must be > 0 [1/s]"),
    (["--grid", "rate=0"], "rate = 0 Hz is not allowed: it must be finite and > 0"),
    (["--grid", "delay=0.5"], "delay = 0.5 is not allowed: a whole number of samples"),
    (["--grid", "current=0.1"], "magnitude 'current' applies to the AUV and the ROV only"),
    (["--systems", "auv", "--grid", "voltage=24"],
     "T200 supply 24 V is not allowed: the measured curves span"),
    (["--grid", "k1"], "--grid 'k1' is not NAME=V1,V2,..."),
    (["--random", "5"], "--random needs at least one --range NAME=LOW:HIGH"),
    (["--random", "5", "--range", "k1=3:1"], "--range 'k1=3:1' is not NAME=LOW:HIGH with LOW < HIGH"),
    ([], "give either --grid NAME=V1,V2,... (a grid) or --random N"),
    (["--grid", "bandwidth=5,20"], "'bandwidth' cannot be swept; known: k1, k2, k3, k4, payload_mass, "
     "inertia_scale, current, noise, bias, rate, delay, friction, voltage, thruster_lag, sensor_noise, "
     "dvl_latency, dvl_rate, fix_rate, encoder_bits, and the controllers' parameters (flatness: allocation)"),
    (["--controllers", "flatness,flatness-dob", "--grid", "bandwidth=5,20"],
     "parameter 'bandwidth' cannot be swept with 'flatness', which does not declare it"),
    (["--controllers", "flatness-dob", "--grid", "bandwidth=5,1e4"],
     "controller 'flatness-dob': parameter bandwidth = 10000 rad/s is not allowed: it must be > 0 and below"),
    (["--controllers", "flatness-dob", "--random", "3", "--range", "bandwidth=0:5"],
     "parameter bandwidth = 0 rad/s is not allowed"),
    (["--controllers", "flatness-dob", "--grid", "bandwidth=5", "--param", "bandwidth=3"],
     "parameter 'bandwidth' is both swept and held fixed (--param); give it once"),
    (["--grid", "k1=5", "--param", "boundary_layer=3"],
     "no controller given has parameter 'boundary_layer' (flatness: allocation)"),
]


@pytest.mark.parametrize("argv, fragment", BAD)
def test_bad_sweeps_are_one_line_and_exit_2(tmp_path, argv, fragment):
    proc = run_bench("sweep", *argv, "--out", str(tmp_path / "s"), cwd=tmp_path)
    assert proc.returncode == 2 and fragment in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "s").exists()


def _rows(folder):
    lines = (folder / "results.jsonl").read_text().splitlines()
    return {(r["controller"], json.dumps(r["point"], sort_keys=True)): without_timing(r)
            for r in map(json.loads, lines)}


def test_a_sweep_writes_rows_a_report_and_resumes(tmp_path):
    grid = ["--controllers", "flatness,flatness-dob", "--grid", "k1=2,5", "--grid", "k2=10,20",
            "--duration", "3", "--jobs", "2"]
    out = tmp_path / "s"
    first = run_bench("sweep", *grid, "--out", str(out), cwd=tmp_path, timeout=300)
    assert first.returncode == 0, first.stderr
    rows = _rows(out)
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows.values())
    report = (out / "sweep.md").read_text()
    assert "#### arm, flatness: median rms e13, k1 (rows) x k2 (columns)" in report
    cell = rows[("flatness", json.dumps({"k1": 5.0, "k2": 20.0}, sort_keys=True))]["metrics"]["rms_e13"]
    assert "| 5 | " in report and f"{cell:.3g}" in report  # the table shows the row's value
    again = run_bench("sweep", *grid, "--out", str(out), "--resume", cwd=tmp_path, timeout=300)
    assert again.returncode == 0 and "8 already in" in again.stderr, again.stderr
    other_grid = ["--controllers", "flatness,flatness-dob", "--grid", "k1=2,5", "--grid", "k2=10",
                  "--duration", "3"]
    other = run_bench("sweep", *other_grid, "--out", str(out), "--resume", cwd=tmp_path)
    assert other.returncode == 2 and "was run with sweep = " in other.stderr, other.stderr  # refused


@pytest.mark.ci  # Ray starts a cluster: .ci/run runs it, not the quick command
def test_a_sweep_on_ray_gives_the_rows_of_the_local_pool(tmp_path):
    pytest.importorskip("ray")
    grid = ["--controllers", "flatness,flatness-dob", "--grid", "k1=2,5", "--grid", "k2=10,20",
            "--duration", "3", "--jobs", "2"]
    local = run_bench("sweep", *grid, "--out", str(tmp_path / "s"), cwd=tmp_path, timeout=300)
    assert local.returncode == 0, local.stderr
    on_ray = run_bench("sweep", *grid, "--out", str(tmp_path / "r"), "--executor", "ray", cwd=tmp_path,
                       timeout=300)
    assert on_ray.returncode == 0, on_ray.stderr
    assert _rows(tmp_path / "r") == _rows(tmp_path / "s")


def test_the_sweep_figure_is_a_png_of_the_robustness_curves(tmp_path):
    pytest.importorskip("matplotlib")
    from PIL import Image

    proc = run_bench("sweep", "--grid", "payload_mass=0,0.2", "--grid", "bias=0,1", "--duration", "3",
                     "--out", str(tmp_path / "s"), cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    with Image.open(tmp_path / "s" / "sweep.png") as image:
        assert image.format == "PNG" and image.size[0] > 2 * image.size[1] > 300  # two panels side by side
    assert [p.name for p in (tmp_path / "s").glob(".*")] == []  # written atomically


def test_a_batched_sweep_gives_the_one_run_rows_and_parquet_holds_them(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    grid = ["--controllers", "flatness,ctc", "--grid", "k1=3,4,5,6", "--grid", "payload_mass=0,0.2",
            "--duration", "3.2", "--jobs", "2"]  # batches of four (a payload changes MuJoCo's layout)
    batched = run_bench("sweep", *grid, "--out", str(tmp_path / "b"), "--parquet", cwd=tmp_path, timeout=300)
    assert batched.returncode == 0, batched.stderr
    alone = run_bench("sweep", *grid, "--out", str(tmp_path / "a"), "--no-batch", cwd=tmp_path, timeout=300)
    assert alone.returncode == 0, alone.stderr
    rows = _rows(tmp_path / "b")
    assert rows == _rows(tmp_path / "a") and len(rows) == 16
    frame = pd.read_parquet(tmp_path / "b" / "results.parquet")
    assert len(frame) == 16 and {"point_k1", "point_payload_mass", "rms_e13"} <= set(frame.columns)
    for (controller, point), row in rows.items():
        point = json.loads(point)
        (value,) = frame[(frame.controller == controller) & (frame.point_k1 == point["k1"])
                         & (frame.point_payload_mass == point["payload_mass"])].rms_e13
        assert value == row["metrics"]["rms_e13"]
    assert [p.name for p in (tmp_path / "b").glob(".*")] == []  # written atomically


def test_random_samples_are_reported_in_bins_of_equal_width():
    from bench.sweep import BINS, binning, report

    rng = np.random.default_rng(3)
    rows = []
    for k1, k2 in rng.uniform((2.0, 10.0), (10.0, 40.0), size=(500, 2)):
        rms = 1.0 / k2  # a known surface: the binned medians fall along k2, bin after bin
        rows.append({"system": "arm", "controller": "flatness", "status": "ok", "point": {"k1": k1, "k2": k2},
                     "metrics": {"rms_e13": rms}})
    at, binned = binning(rows, "k1")
    assert binned and len({at(r["point"]["k1"]) for r in rows}) == BINS
    lo = min(r["point"]["k1"] for r in rows)
    hi = max(r["point"]["k1"] for r in rows)
    half = (hi - lo) / (2 * BINS)
    assert at(lo) == pytest.approx(lo + half) and at(hi) == pytest.approx(hi - half)
    text = report(rows, ["k1", "k2"])
    assert len(text) < 5000 and f"{BINS} bins of equal width" in text
    heat_rows = [line for line in text.splitlines() if line.startswith("| ") and "\\" not in line
                 and "system" not in line and "flatness" not in line]
    assert len(heat_rows) == BINS  # k1 bins as rows
    medians = [float(cell) for cell in heat_rows[0].strip("| ").split(" | ")[1:]]
    assert medians == sorted(medians, reverse=True) and len(set(medians)) == BINS
    grid = [dict(r, point={"k1": float(round(r["point"]["k1"])), "k2": 20.0}) for r in rows]
    assert not binning(grid, "k1")[1]  # a grid's values are its own
