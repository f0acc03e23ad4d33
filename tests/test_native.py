"""The C kernels against their NumPy references, and the fallback when a kernel cannot be had."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from flatloops import native
from flatloops.models.rnea_jets import CompiledRneaJets, RneaJets, rnea_jets
from flatloops.parameters.mjcf import asset_path
from flatloops.parameters.robots import urdf_path


def _models():
    planar = pin.buildModelFromMJCF(str(asset_path("planar_arm.xml")))
    tilted = pin.buildModelFromMJCF(str(asset_path("planar_arm.xml")))
    tilted.gravity.linear[:] = [0.0, -9.81, 0.0]  # gravity in the plane of motion
    ur5 = pin.buildModelFromUrdf(urdf_path("ur5"))  # 3-D: tilted axes, offsets, full inertias
    return {"planar": planar, "tilted": tilted, "ur5": ur5}


@pytest.fixture(scope="module")
def library():
    lib = native.load("rnea_jets")
    if lib is None:
        pytest.skip("the C kernel cannot be built here (see the notice on stderr)")
    return lib


@pytest.mark.parametrize("name", ["planar", "tilted", "ur5"])
def test_compiled_rnea_jets_equal_the_numpy_reference(library, name):
    model = _models()[name]
    compiled, reference = CompiledRneaJets(model, library), RneaJets(model)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, v, w = (rng.normal(scale=2.0, size=(3, model.nv)) for _ in range(3))
        expected = reference.torque(q, v, w)
        got = compiled.torque(q, v, w)
        scale = np.abs(expected).max(axis=1, keepdims=True)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * scale.max())
        assert not np.array_equal(got, 0 * got)


def test_compiled_jets_do_not_keep_their_inputs_or_share_their_output(library):
    model = _models()["planar"]
    jets = CompiledRneaJets(model, library)
    rng = np.random.default_rng(0)
    q, v, w = (rng.normal(size=(3, 3)) for _ in range(3))
    first = jets.torque(q, v, w)
    kept = first.copy()
    jets.torque(*(rng.normal(size=(3, 3)) for _ in range(3)))
    np.testing.assert_array_equal(first, kept)  # a later call does not write into an earlier result
    np.testing.assert_array_equal(jets.torque(list(q), list(v), list(w)), kept)  # lists of rows too


def test_the_kernel_is_built_once_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("FLATLOOPS_CACHE", str(tmp_path))
    try:
        first = native.build("rnea_jets")
    except OSError as exc:
        pytest.skip(f"no C compiler here: {exc}")
    assert first.parent == tmp_path and first.name.startswith("rnea_jets-") and first.suffix == ".so"
    stamp = first.stat().st_mtime_ns
    assert native.build("rnea_jets") == first and first.stat().st_mtime_ns == stamp
    assert [p.name for p in tmp_path.iterdir()] == [first.name]  # no temporary left behind


def test_an_edited_header_rebuilds_the_kernels(tmp_path, monkeypatch):
    """The cache name covers the headers beside the sources (field.h): a kernel built before
    an edit of one is not loaded after it."""
    sources = tmp_path / "src"
    sources.mkdir()
    (sources / "k.c").write_text('#include "h.h"\nint flatloops_k(void) { return K; }\n')
    (sources / "h.h").write_text("#define K 1\n")
    monkeypatch.setenv("FLATLOOPS_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_SOURCES", sources)
    try:
        first = native.build("k")
    except OSError as exc:
        pytest.skip(f"no C compiler here: {exc}")
    (sources / "h.h").write_text("#define K 2\n")
    second = native.build("k")
    assert second != first
    assert ctypes.CDLL(str(first)).flatloops_k() == 1 and ctypes.CDLL(str(second)).flatloops_k() == 2


def _fallback(env: dict) -> subprocess.CompletedProcess:
    code = ("import pinocchio as pin\n"
            "from flatloops.models.rnea_jets import RneaJets, rnea_jets\n"
            "from flatloops.parameters.mjcf import asset_path\n"
            "m = pin.buildModelFromMJCF(str(asset_path('planar_arm.xml')))\n"
            "assert all(type(rnea_jets(m)) is RneaJets for _ in range(3))\n")
    return subprocess.run([sys.executable, "-c", code], env={**os.environ, **env}, capture_output=True,
                          text=True, timeout=60)


@pytest.mark.parametrize("env, reason", [
    ({"FLATLOOPS_NATIVE": "0"}, "FLATLOOPS_NATIVE=0"),
    ({"CC": "/nonexistent/cc"}, "no C compiler '/nonexistent/cc'"),
    ({"CC": "false"}, "false failed on rnea_jets.c"),
])
def test_without_the_kernel_numpy_runs_and_says_so_once(tmp_path, env, reason):
    done = _fallback({"FLATLOOPS_CACHE": str(tmp_path / "cache"), **env})
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "C kernel 'rnea_jets' unavailable" in lines[0] and reason in lines[0], lines
    assert "NumPy" in lines[0]


def test_the_flex_arm_runs_the_same_with_either_implementation(library):
    """Metrics of a short closed-loop run, compiled vs NumPy jets: equal to round-off."""
    from flatloops.runner.case import run_case
    from flatloops.systems import SYSTEMS

    system = SYSTEMS.get("flexarm")

    def metrics():  # 1 s into the steady part, so that every metric below has a value
        return run_case(system, 3, duration=system.steady_after + 1.0).metrics

    compiled = metrics()
    import flatloops.models.flex_arm as flex_arm

    original = flex_arm.rnea_jets
    flex_arm.rnea_jets = RneaJets
    try:
        reference = metrics()
    finally:
        flex_arm.rnea_jets = original
    assert type(rnea_jets(pin.buildModelFromMJCF(str(asset_path("planar_arm.xml"))))) is CompiledRneaJets
    for key in ("rms_e13", "max_e13", "rms_e46", "effort"):
        value = getattr(reference, key)
        assert value is not None and value > 0, key  # a comparison of something
        assert getattr(compiled, key) == pytest.approx(value, rel=1e-9), key


def _columns_models():
    """Per vehicle: its models (nominal and mismatched parameters), and the calls of its columns
    kernel as (name, function of (model, x13, x46, w, w_dot))."""
    from flatloops.models.auv import AUVModel
    from flatloops.models.rov import ROVModel
    from flatloops.scenarios import ROV_MISMATCH, _auv_mismatch

    shared = [("rate", lambda m, x13, x46, w, wd: m.stage1.rate(x13, x46)),
              ("star", lambda m, x13, x46, w, wd: m.stage1.pull_back(x13, x46, w, wd)[0]),
              ("star_dot", lambda m, x13, x46, w, wd: m.stage1.pull_back(x13, x46, w, wd)[1]),
              ("drift", lambda m, x13, x46, w, wd: m.drift(x13, x46))]
    return {
        "auv": (3, [lambda: AUVModel(), lambda: AUVModel(_auv_mismatch())],
                [*shared, ("input_for", lambda m, x13, x46, w, wd: m.input_for(x13, x46, wd))]),
        "rov": (6, [lambda: ROVModel(), lambda: ROVModel(ROV_MISMATCH)],
                [*shared, ("transpose", lambda m, x13, x46, w, wd: m.stage1.transpose(x13, w))]),
    }


@pytest.mark.parametrize("vehicle", ["auv", "rov"])
def test_the_vehicles_columns_kernels_are_bitwise_the_numpy_form(vehicle):
    """The AUV's and the ROV's columns arithmetic (drift, closed-form input, the stage-1 map, its
    pull-back and transpose), in C, against the NumPy form on random states over nine decades
    (cos and sin of large angles), with NaN and inf, as transposed views (what a batch hands
    them) and contiguous: every bit equal."""
    n, makers, calls = _columns_models()[vehicle]
    for make in makers:
        compiled, reference = make(), make()
        if compiled._kernel() is None:
            pytest.skip("the C kernel cannot be built here (see the notice on stderr)")
        reference._compiled.kernel = None  # the NumPy form
        assert reference._kernel() is None
        rng = np.random.default_rng(11)
        for copies in (1, 6, 64, 500):
            for trial in range(12):
                x13, x46, w, w_dot = (rng.normal(size=(n, copies)) * 10.0 ** rng.uniform(-3, 6)
                                      for _ in range(4))
                if trial == 0:
                    x13[-1, 0], x46[1, -1], w[0, 0] = np.nan, np.inf, -np.inf
                view = np.ascontiguousarray(x13.T).T  # copies-first storage, as a batch's
                for name, call in calls:
                    with np.errstate(invalid="ignore", over="ignore"):
                        want = call(reference, x13, x46, w, w_dot)
                    got = call(compiled, view, x46, w, w_dot)
                    assert got.shape == want.shape and np.array_equal(got, want, equal_nan=True), \
                        (name, copies, trial)


@pytest.mark.parametrize(("backstepping", "disturbed"),
                         [(False, False), (True, False), (False, True), (True, True)])
def test_the_auv_s_fused_successive_loops_are_bitwise_the_numpy_form_stage_by_stage(backstepping, disturbed):
    """``auv_loops`` (the whole two-stage law of a batch in one C call: flatness, backstepping,
    flatness-dob, flatness-i) against the engine's stage-by-stage NumPy form, on random states,
    references, per-copy gains and disturbance estimates over nine decades (NaN and inf too):
    the input, the jet of x46*, both errors and V, every bit."""
    from flatloops.method.loops import successive_loops
    from flatloops.models.auv import AUVModel
    from flatloops.scenarios import _auv_mismatch
    from flatloops.trajectories.base import Reference

    for params in (None, _auv_mismatch()):
        fused = AUVModel() if params is None else AUVModel(params)
        reference = AUVModel() if params is None else AUVModel(params)
        if fused._kernel() is None:
            pytest.skip("the C kernel cannot be built here (see the notice on stderr)")
        reference._compiled.kernel = None  # the NumPy form, stage by stage
        assert reference.fused_loops(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 3, 2)),
                                     [np.ones((2, 3, 2)), np.ones((1, 3, 2))]) is None
        rng = np.random.default_rng(5)
        for copies in (1, 6, 64):
            for trial in range(12):
                scale = 10.0 ** rng.uniform(-3, 6)
                x13, x46 = (rng.normal(size=(3, copies)) * scale for _ in range(2))
                ref = Reference(*(rng.normal(size=(3, copies)) * scale for _ in range(3)))
                k1, k2 = rng.uniform(0.1, 20, size=(3, copies)), rng.uniform(0.1, 20, size=(3, copies))
                gains = [np.array([k1, k1]), k2[None]]  # as a batch stacks the stage gains
                sigma = rng.normal(size=(3, copies)) * scale if disturbed else None
                if trial == 0:
                    x13[2, 0], x46[1, -1], ref.v[0, 0] = np.nan, np.inf, -np.inf
                view = np.ascontiguousarray(x13.T).T  # copies-first storage, as a batch's
                with np.errstate(invalid="ignore", over="ignore"):
                    want = successive_loops(reference, gains, x13, x46, ref, backstepping,
                                            disturbance=sigma)
                    got = successive_loops(fused, gains, view, x46, ref, backstepping, disturbance=sigma)
                pairs = (("u", got.u, want.u), ("x46*", got.virtual[0], want.virtual[0]),
                         ("z1", got.errors[0], want.errors[0]), ("z2", got.errors[1], want.errors[1]),
                         ("V", got.lyapunov, want.lyapunov))
                for name, a, b in pairs:
                    assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), (name, copies, trial)


@pytest.mark.parametrize("vehicle", ["auv", "rov"])
def test_the_vehicles_measurement_kernels_are_bitwise_the_python_form(vehicle):
    """The AUV's and the ROV's measurement of many copies (what a batch calls at every instant),
    in C, against their Python form on random positions and velocities over nine decades (cos and
    sin of large angles; the ROV's quaternions unnormalised, near the pitch's +-90 deg clamp),
    with NaN and inf, from a batch's row-major views and from strided ones: every bit equal, and
    fresh arrays each call (a batch keeps them). A zero quaternion, where the Python form divides
    by zero, raises as it does."""
    from flatloops.plants.auv import AUVPlant
    from flatloops.plants.rov import ROVPlant

    plant = {"auv": AUVPlant, "rov": ROVPlant}[vehicle]
    with plant() as compiled, plant() as reference:
        reference._compiled.kernel = None  # the Python form
        nq, nv = compiled.model.nq, compiled.model.nv
        rng = np.random.default_rng(5)
        for copies in (1, 7, 64, 300):
            for trial in range(10):
                qpos = rng.normal(size=(copies, nq)) * 10.0 ** rng.uniform(-3, 6)
                qvel = rng.normal(size=(copies, nv)) * 10.0 ** rng.uniform(-3, 6)
                if trial == 0:
                    qpos[0, :], qvel[-1, :] = np.nan, np.inf
                if trial == 1 and vehicle == "rov":  # pitch at the clamp: 2 (w y - z x) = +-1
                    half = 0.5 ** 0.5
                    qpos[:, 3:7] = [[half, 0.0, s * half, 0.0] for s in rng.choice([-1, 1], copies)]
                wide = np.zeros((copies, nq + 3))
                wide[:, 1:nq + 1] = qpos  # a strided view, as an index into more columns gives
                with np.errstate(invalid="ignore", over="ignore"):
                    want = reference.measure_rows(qpos, qvel)
                    got = compiled.measure_rows(wide[:, 1:nq + 1], qvel)
                    again = compiled.measure_rows(qpos, qvel)
                if compiled._compiled.kernel is None:
                    pytest.skip("the C kernel cannot be built here (see the notice on stderr)")
                for g, w in zip(got, want, strict=True):
                    assert g.shape == w.shape == (copies, {"auv": 3, "rov": 6}[vehicle])
                    assert np.array_equal(g, w, equal_nan=True), (copies, trial)
                assert got[0] is not again[0] and np.array_equal(got[0], again[0], equal_nan=True)
        if vehicle == "rov":
            qpos[2, 3:7] = 0.0
            for p in (compiled, reference):
                with pytest.raises(ZeroDivisionError):
                    p.measure_rows(qpos, qvel)


@pytest.mark.parametrize("law", ["ctc", "smc"])
def test_the_auv_s_fused_ctc_and_smc_are_bitwise_their_numpy_form(law):
    """``auv_ctc`` and ``auv_smc`` (a batch's whole ctc or smc step on the AUV in one C call)
    against the law's NumPy columns form, on random states, references and per-copy constants
    over nine decades (NaN and inf too, smc's surface inside and outside its boundary layer): the
    input, the setpoint (and ctc's its derivative) and V, every bit."""
    from flatloops.controllers.vectorised import ColumnBatch
    from flatloops.models.auv import AUVModel
    from flatloops.runner.case import start_case
    from flatloops.trajectories.base import Reference

    cases = [start_case("auv", tr, 0.1, controller=law, scenarios=(scenario,))
             for tr, scenario in ((1, "nominal"), (2, "mismatch"), (3, "nominal"))]
    for c in cases:
        c.case.plant.close()
    fused, numpy = (ColumnBatch([s.law for s in cases]) for _ in range(2))
    if fused.proto.model._kernel() is None:
        pytest.skip("the C kernel cannot be built here (see the notice on stderr)")
    model = numpy.proto.model = AUVModel(fused.proto.model.params)
    model._compiled.kernel = None  # the NumPy form
    numpy.proto._stage1 = model.stage1
    shapes = {"ctc": [(3, 3)] * 2, "smc": [(3, 3), (3, 3), (3,), (3,)]}[law]
    constants = tuple(np.ones(shape) for shape in shapes)
    assert fused.proto.model.fused_law(law, np.zeros((3, 3)), np.zeros((3, 3)), [np.zeros((3, 3))] * 3,
                                       constants) is not None
    assert model.fused_law(law, np.zeros((3, 3)), np.zeros((3, 3)), [np.zeros((3, 3))] * 3, constants) is None
    rng = np.random.default_rng(11)
    for trial in range(30):
        scale = 10.0 ** rng.uniform(-3, 6)
        x13, x46 = (rng.normal(size=(3, 3)) * scale for _ in range(2))
        ref = Reference(*(rng.normal(size=(3, 3)) * scale for _ in range(3)))
        if trial == 0:
            x13[2, 0], x46[1, -1], ref.v[0, 0] = np.nan, np.inf, -np.inf
        rows = tuple(np.ascontiguousarray(a.T) for a in (x13, x46))  # a batch's rows
        with np.errstate(invalid="ignore", over="ignore"):
            got = fused.step(0.0, *rows, Reference(*(np.ascontiguousarray(f.T) for f in ref)))
            want = numpy.step(0.0, *rows, Reference(*(np.ascontiguousarray(f.T) for f in ref)))
        for name in ("u", "x46_star", "x46_star_dot", "lyapunov"):
            a, b = getattr(got, name), getattr(want, name)
            assert (a is None) == (b is None), name
            if a is not None:
                assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), (law, name, trial)
