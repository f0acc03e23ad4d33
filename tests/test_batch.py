"""Batched runs (flatloops.runner.batch): every copy's run bitwise equal to the single run, on every
system, controller and scenario; the vectorised laws equal to each copy's own step; copies that
fail end alone; what cannot be batched runs alone with the same rows."""

from __future__ import annotations

import numpy as np
import pytest

from flatloops.controllers import CONTROLLERS, ControlOutput, LoopedBatch, Setup, SuccessiveLoops, resolve
from flatloops.controllers.integral import IntegralSuccessiveLoops
from flatloops.controllers.vectorised import ColumnBatch
from flatloops.method.gains import Gains
from flatloops.models.auv import AUVModel
from flatloops.runner.batch import batchable, layout, simulate_batch, state_shape
from flatloops.runner.batch_rows import copies_per_task, plan, run_rows
from flatloops.runner.case import start_case
from flatloops.runner.evaluation import case_arguments, case_conditions, matrix, run_row
from flatloops.runner.sim import simulate
from flatloops.systems import SYSTEMS
from flatloops.trajectories.base import Reference, Reference4
from flatloops.util.compute_time import without_timing

SYSTEM_NAMES = ("arm", "auv", "ur5", "panda", "flexarm", "flexarm-stiff", "rov")
#: the built-in laws whose step takes columns, by the systems where their model does
COLUMN_LAWS = ("flatness", "backstepping", "ctc", "pd", "smc", "flatness-i", "flatness-dob", "adaptive",
               "rigid-ctc", "composite", "flat-ff-pd")
RUN_FIELDS = ("t", "x13_ref", "u", "e13", "e46", "lyapunov")


def _start(system, controller, scenario, trajectory, seed=0, duration=1.0):
    return start_case(system, trajectory, duration, controller=controller, scenarios=(scenario,), seed=seed)


def _single(started):
    c = started.case
    with c.plant:
        return simulate(c.plant, started.law, c.trajectory, c.duration, c.rate, noise=c.noise, delay=c.delay,
                        reference=c.reference, label=started.label, input_bias=c.input_bias)


def _batched(started, counts=None, keep_states=False):
    cases = [s.case for s in started]
    first = cases[0]
    try:
        return simulate_batch([c.plant for c in cases], [s.law for s in started],
                              [c.reference for c in cases],
                              first.t, first.rate, [c.trajectory.initial_state() for c in cases],
                              [c.noise for c in cases], first.delay, [s.label for s in started],
                              [c.input_bias for c in cases], counts=counts, keep_states=keep_states)
    finally:
        for c in cases:
            c.plant.close()


def _assert_same_run(batched, single, what):
    for name in RUN_FIELDS:
        a, b = getattr(batched, name), getattr(single, name)
        assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), f"{what}: {name}"
    assert batched.status == single.status, what
    assert str(batched.failure) == str(single.failure), what
    assert (batched.substeps, batched.physics_dt) == (single.substeps, single.physics_dt), what
    assert np.array_equal(batched.u_limits, single.u_limits), what


def _ci_cases(system):
    """Every controller on ``system`` in every scenario: trajectory 3 (noise: two seeds), plus a
    second trajectory where a group would hold one copy (mismatch's payload, slow's rate)."""
    out = []
    for controller in CONTROLLERS.keys():
        if not resolve(controller).supports(system):
            continue
        # MPC (copy by copy, a solver per copy: ~50x the others' cost) on a plant scenario, the
        # random one and the other rate; the copy-by-copy path is every other case's too
        scenarios = (("mismatch", "noise", "slow") if controller == "mpc" else
                     ("nominal", "mismatch", "noise", "disturbance", "saturation", "bias", "slow"))
        for scenario in scenarios:
            seeds = (0, 1) if scenario == "noise" else (0,)
            trajectories = (3, 5) if scenario in ("mismatch", "slow") else (3,)
            out += [(controller, scenario, tr, seed) for tr in trajectories for seed in seeds]
    return out


@pytest.mark.slow
# the paper's two case studies in the quick command; .ci/run runs every system (pytest -m ci)
@pytest.mark.parametrize("system", [s if s in ("arm", "auv") else pytest.param(s, marks=pytest.mark.ci)
                                    for s in SYSTEM_NAMES])
def test_batched_runs_are_bitwise_the_single_runs_on_every_controller_and_scenario(system):
    cases = _ci_cases(system)
    groups: dict[tuple, list] = {}
    for case in cases:
        started = _start(system, *case)
        key = (case[0], started.case.rate, state_shape(started.case.plant.model))
        groups.setdefault(key, []).append((case, started))
    for (controller, _, _), members in groups.items():
        assert len(members) >= 2  # a real batch every time
        counts: dict = {}
        runs = _batched([s for _, s in members], counts)
        if controller in COLUMN_LAWS:
            assert counts.get("alone", 0) == 0 and counts["vectorised"] > 0, controller
        for (case, _), run in zip(members, runs, strict=True):
            _assert_same_run(run, _single(_start(system, *case)), f"{system} {case}")


@pytest.mark.parametrize(("system", "controller"), [(s, c) for s in SYSTEM_NAMES for c in COLUMN_LAWS
                                                   if resolve(c).supports(s)])
def test_the_vectorised_law_is_each_copys_own_step(system, controller):
    spec = resolve(controller)
    sys_ = SYSTEMS.get(system)
    n = sys_.n
    rng = np.random.default_rng(7)
    m = len(sys_.u_labels)  # the inputs: n, or the ROV's 8 thrusters
    limits = [np.full(m, np.inf), np.full(m, 0.5)]  # one copy saturates: flatness-i holds its integral
    setups = []
    for i in range(3):
        info = Setup.of(system).system
        info = type(info)(info.name, n, info.x13_labels, info.x46_labels, info.u_labels, limits[i % 2],
                          info.control_period)
        start = Reference(rng.normal(size=n) * 0.1, np.zeros(n), np.zeros(n))
        more = [np.full(n, 40.0 + 5 * i) for _ in sys_.more_gains]  # the elastic arm's K3, K4
        gains = Gains.of(np.full(n, 4.0 + i), np.full(n, 15.0 + 2 * i), n, *more)
        setups.append(Setup(info, sys_.make_model(), gains, start))
    chain = sys_.stages > 2  # the elastic arm: (q, theta) and four derivatives of the reference
    sample, width = (Reference4, 2 * n) if chain else (Reference, n)
    alone = [spec.build(s) for s in setups]
    together = [spec.build(s) for s in setups]
    batch = type(together[0]).batch(together)
    assert isinstance(batch, ColumnBatch)
    for k in range(3):  # three instants: the state a law carries moves on the same
        x13, x46 = (rng.normal(size=(3, width)) * 0.3 for _ in range(2))
        ref = sample(*(rng.normal(size=(3, n)) * 0.3 for _ in sample._fields))
        out = batch.step(0.001 * k, x13, x46, ref)
        for i, c in enumerate(alone):
            single = c.step(0.001 * k, x13[i], x46[i], sample(*(f[i] for f in ref)))
            for field in ("u", "x46_star", "x46_star_dot", "lyapunov"):
                mine, theirs = getattr(out, field), getattr(single, field)
                assert (mine is None) == (theirs is None), field
                if mine is not None:
                    assert np.array_equal(mine[i], theirs), (field, k, i)
            for name, value in (single.estimates or {}).items():
                assert np.array_equal(out.estimates[name][i], value), name
    batch.sync()  # the copies' own objects now hold the state the batch carried
    for c, ref in zip(together, alone, strict=True):
        for path in c.column_state:
            obj_a, obj_b = c, ref
            for part in path.split("."):
                obj_a, obj_b = getattr(obj_a, part), getattr(obj_b, part)
            assert np.array_equal(obj_a, obj_b), path


@pytest.mark.parametrize("system", SYSTEM_NAMES)
def test_a_batch_of_one_copy_is_vectorised_and_is_the_single_run(system):
    """Where every copy but one has ended, the batch goes on with columns of one copy: each
    law's columns form must keep the copies axis at one copy (Pinocchio's rneaInParallel gave
    a vector there, which ended the suite with a ColumnsMismatch)."""
    for controller in COLUMN_LAWS:
        if not resolve(controller).supports(system):
            continue
        counts: dict = {}
        (run,) = _batched([_start(system, controller, "nominal", 3, duration=0.05)], counts)
        assert counts.get("alone", 0) == 0 and counts["vectorised"] == len(run.t), controller
        _assert_same_run(run, _single(_start(system, controller, "nominal", 3, duration=0.05)), controller)


def test_only_classes_that_say_so_are_vectorised():
    class Mine(IntegralSuccessiveLoops):  # changes nothing, says nothing: looped
        pass

    setups = [Setup.of("arm") for _ in range(2)]
    assert isinstance(Mine.batch([Mine(s) for s in setups]), LoopedBatch)
    class Rows(AUVModel):  # a model that does not take columns
        columns = False

    gains = SYSTEMS.get("auv").default_gains()
    laws = [SuccessiveLoops(Setup.for_model(Rows(), gains)) for _ in range(2)]
    assert isinstance(SuccessiveLoops.batch(laws), LoopedBatch)
    flex = [resolve("flatness").build(Setup.of("flexarm")) for _ in range(2)]  # its model does
    assert isinstance(type(flex[0]).batch(flex), ColumnBatch)


class Flaky:
    """Raises at t >= 0.2 s on the copy made with ``raise_at``; returns NaN from 0.3 s on the one
    with ``nan_at``; a PD otherwise (no V on odd copies: the runaway check must not count it)."""

    def __init__(self, raise_at=None, nan_at=None, with_v=True):
        self.raise_at, self.nan_at, self.with_v = raise_at, nan_at, with_v

    def step(self, t, x13, x46, ref):
        if self.raise_at is not None and t >= self.raise_at:
            raise RuntimeError("flaky")
        u = -10.0 * (x13 - ref.p) - (x46 - ref.v)
        if self.nan_at is not None and t >= self.nan_at:
            u = u * np.nan
        return ControlOutput(u, None, None, float(u @ u) if self.with_v else None)


class TurnsNaN(SuccessiveLoops):
    """``flatness`` copy by copy (the class declares no columns); the copy made with ``nan_at``
    returns a NaN input from then on [s], the one made with ``huge_v_at`` a V of 1e300."""

    def __init__(self, setup, nan_at=None, huge_v_at=None):
        super().__init__(setup)
        self.nan_at, self.huge_v_at = nan_at, huge_v_at

    def step(self, t, x13, x46, ref):
        out = super().step(t, x13, x46, ref)
        if self.huge_v_at is not None and t >= self.huge_v_at:
            out = out._replace(lyapunov=1e300)
        return out._replace(u=out.u * np.nan) if self.nan_at is not None and t >= self.nan_at else out


class ColumnsThatRaise(IntegralSuccessiveLoops):
    """flatness-i whose vectorised call raises from 0.25 s on, where no copy's own step does: a
    bug of its columns form, which the batch must report (never hide behind copy-by-copy)."""

    columns = True

    def step(self, t, x13, x46, ref):
        if x13.ndim == 2 and t >= 0.25:
            raise RuntimeError("no columns today")
        return super().step(t, x13, x46, ref)


class OneCopyRaises(IntegralSuccessiveLoops):
    """flatness-i of which one copy (``doomed``) raises from 0.25 s on, alone or in columns: the
    batch must find it copy by copy from the copies' own state, which it wrote back, end it, and
    go on vectorised with the others."""

    columns = True
    column_constants = (*IntegralSuccessiveLoops.column_constants, "doomed")
    doomed = False

    def step(self, t, x13, x46, ref):
        if t >= 0.25 and np.any(self.doomed):
            raise RuntimeError("this copy fails")
        return super().step(t, x13, x46, ref)


def test_copies_that_fail_end_alone_and_the_others_go_on():
    laws = [Flaky(), Flaky(raise_at=0.2), Flaky(nan_at=0.3, with_v=False), Flaky(with_v=False)]
    started = [_start("arm", "flatness", "nominal", tr) for tr in (1, 2, 3, 4)]
    for s, law in zip(started, laws, strict=True):
        s.law = law
    runs = _batched(started)
    assert [r.status for r in runs] == ["ok", "failed", "diverged", "ok"]
    for tr, law, run in zip((1, 2, 3, 4), laws, runs, strict=True):
        single = _start("arm", "flatness", "nominal", tr)
        single.law = law
        _assert_same_run(run, _single(single), f"trajectory {tr}")


def test_copies_of_two_data_layouts_share_a_batch_and_end_alone():
    """The arm's mismatch payload is a body of its own (another MuJoCo data layout): those copies
    step in the same batch (a physics batch per layout) beside the others, with the disturbed
    ones, bitwise the single runs, also when copies of either layout end early."""
    cases = [("nominal", 1), ("mismatch", 2), ("disturbance", 3), ("mismatch", 4), ("disturbance", 5),
             ("mismatch", 6)]
    laws = [Flaky(), Flaky(raise_at=0.2), Flaky(), Flaky(nan_at=0.3), Flaky(raise_at=0.4), Flaky()]

    def started():
        out = [_start("arm", "flatness", scenario, tr) for scenario, tr in cases]
        for s, law in zip(out, laws, strict=True):
            s.law = law
        return out

    first = started()
    assert len({layout(s.case.plant.model) for s in first}) == 2  # two physics batches
    runs = _batched(first)
    assert [r.status for r in runs] == ["ok", "failed", "ok", "diverged", "failed", "ok"]
    for (scenario, tr), run, alone in zip(cases, runs, started(), strict=True):
        _assert_same_run(run, _single(alone), f"{scenario} trajectory {tr}")
    columns = [_start("arm", "flatness", scenario, tr) for scenario, tr in cases]  # the vectorised law
    for (scenario, tr), run in zip(cases, _batched(columns), strict=True):
        _assert_same_run(run, _single(_start("arm", "flatness", scenario, tr)), f"{scenario} {tr} columns")


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_a_batch_makes_no_data_per_plant_and_each_plant_then_holds_its_final_state(system):
    """The batch resets its plants in one scratch ``MjData`` per layout and steps them as rows
    of state: no plant makes an ``MjData`` (0.4 ms each); a plant's data, made when first read,
    holds the state a single run leaves in it, bitwise, also for a copy that ended early."""
    cases = [("nominal", 1), ("mismatch", 2), ("disturbance", 3)]
    laws = (Flaky(), Flaky(raise_at=0.2), Flaky())
    started = [_start(system, "flatness", scenario, tr) for scenario, tr in cases]
    for s, law in zip(started, laws, strict=True):
        s.law = law
    plants = [s.case.plant for s in started]
    runs = _batched(started)
    assert [r.status for r in runs] == ["ok", "failed", "ok"]
    assert all(p._data is None for p in plants)
    for (scenario, tr), plant, law in zip(cases, plants, laws, strict=True):
        alone = _start(system, "flatness", scenario, tr)
        alone.law = law
        _single(alone)
        want = alone.case.plant.data
        for field in ("time", "qpos", "qvel", "act", "ctrl", "qfrc_applied"):
            assert np.array_equal(getattr(plant.data, field), getattr(want, field)), (scenario, field)


@pytest.mark.parametrize("system", ["arm", "auv", "rov"])
def test_the_episode_kernel_keeps_the_records_and_inputs_of_the_numpy_form(system, monkeypatch):
    """An instant's bookkeeping in C (flatloops/native/episode.c: records, the runaway bound,
    inputs and bias on the actuators, the reset check, the gather of two data layouts) against
    the episode without the kernel: the same runs bit for bit on every scenario that reaches it,
    vectorised and copy by copy, with a copy whose input turns NaN and one whose V runs away (their
    bounds fail: the NumPy form ends them); and the kernel did the instants where every copy ran."""
    from flatloops.runner import batch, episode_kernel

    cases = [("nominal", 1), ("mismatch", 2), ("noise", 3), ("disturbance", 4), ("saturation", 5),
             ("bias", 6)]

    def started(flaky):
        out = [_start(system, "flatness", scenario, tr) for scenario, tr in cases]
        for j, s in enumerate(out if flaky else ()):  # copy 1 turns NaN, or copy 3's V runs away
            s.law = TurnsNaN(s.law.setup, nan_at=0.3 if (flaky, j) == ("nan", 1) else None,
                             huge_v_at=0.2 if (flaky, j) == ("v", 3) else None)
        return out

    done = []
    record = episode_kernel.EpisodeKernel.record
    monkeypatch.setattr(episode_kernel.EpisodeKernel, "record",
                        lambda self, *a: done.append(record(self, *a)) or done[-1])
    kinds = (None, "nan", "v")
    kernel = [_batched(started(flaky)) for flaky in kinds]
    assert done.count(True) > 0.25 * len(done)  # the instants before a copy ended and every vectorised one
    assert done.count(False) == 2  # the NaN's and the huge V's instants: the NumPy form decided
    monkeypatch.setattr(batch, "episode_kernel", lambda episode: None)
    numpy = [_batched(started(flaky)) for flaky in kinds]
    assert [r.status for r in numpy[1]] == ["ok", "diverged", "ok", "ok", "ok", "ok"]
    assert [r.status for r in numpy[2]] == ["ok", "ok", "ok", "diverged", "ok", "ok"]
    for runs, alike in zip(kernel, numpy, strict=True):
        for (scenario, tr), a, b in zip(cases, runs, alike, strict=True):
            _assert_same_run(a, b, f"{system} {scenario} {tr}")


def test_a_copy_mujoco_resets_ends_alone_with_the_kernel_and_without(monkeypatch):
    """The arm at 100 Hz with K2 = 5000 on one copy: MuJoCo resets it (unstable physics) within
    a few steps; the kernel's reset check ends it alone, as the NumPy form and the single run do."""
    from flatloops.runner import batch

    def started():
        return [start_case("arm", tr, 0.3, rate=100.0, k2=5000.0 if tr == 1 else None) for tr in (2, 1, 3)]

    kernel = _batched(started())
    assert [r.status for r in kernel] == ["ok", "diverged", "ok"]
    assert "unstable physics" in str(kernel[1].failure)
    monkeypatch.setattr(batch, "episode_kernel", lambda episode: None)
    for tr, a, b in zip((2, 1, 3), kernel, _batched(started()), strict=True):
        _assert_same_run(a, b, f"trajectory {tr}")
    for tr, run, alone in zip((2, 1, 3), kernel, started(), strict=True):
        _assert_same_run(run, _single(alone), f"trajectory {tr} alone")


def test_a_vectorised_law_that_raises_goes_on_copy_by_copy_from_the_copies_state():
    scenarios = ("nominal", "bias", "saturation")
    started = [_start("auv", OneCopyRaises, scenario, 3) for scenario in scenarios]
    started[1].law.doomed = True
    counts: dict = {}
    runs = _batched(started, counts)
    assert counts == {"vectorised": 250 + 750, "alone": 1}  # one instant copy by copy, then columns
    assert [r.status for r in runs] == ["ok", "failed", "ok"]
    for scenario, run in zip(scenarios, runs, strict=True):
        single = _start("auv", OneCopyRaises, scenario, 3)
        single.law.doomed = scenario == "bias"
        _assert_same_run(run, _single(single), scenario)


def test_a_columns_step_that_fails_where_no_copy_does_is_refused():
    from flatloops.controllers.vectorised import ColumnsMismatch

    started = [_start("auv", ColumnsThatRaise, scenario, 3) for scenario in ("nominal", "bias", "saturation")]
    with pytest.raises(ColumnsMismatch, match="at t = 0.2500 s its columns step raised RuntimeError"):
        _batched(started)


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_a_batch_told_its_estimates_are_not_kept_skips_them_and_steps_the_same(system, monkeypatch):
    """``report_estimates = False`` (a batch without recordings): the same outputs bit for bit,
    no estimates, and ``flatness-dob`` no longer solves for its input-units estimate."""
    started = [[_start(system, "flatness-dob", "bias", tr) for tr in (2, 3)] for _ in range(2)]
    for s in started[0] + started[1]:
        s.case.plant.close()  # only the laws step here
    kept, skipped = (type(copies[0].law).batch([s.law for s in copies]) for copies in started)
    assert kept.report_estimates
    skipped.report_estimates = False
    from flatloops.controllers import disturbance_observer

    solves = []
    solve = disturbance_observer.solve
    monkeypatch.setattr(disturbance_observer, "solve", lambda *a: solves.append(1) or solve(*a))
    rng = np.random.default_rng(3)
    n = SYSTEMS.get(system).n
    for k in range(3):
        x13, x46 = (rng.normal(size=(2, n)) * 0.3 for _ in range(2))
        ref = Reference(*(rng.normal(size=(2, n)) * 0.3 for _ in range(3)))
        a, b = kept.step(0.001 * k, x13, x46, ref), skipped.step(0.001 * k, x13, x46, ref)
        for field in ("u", "x46_star", "x46_star_dot", "lyapunov"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), field
        assert a.estimates["input_disturbance"].shape == (2, n) and b.estimates is None
    assert len(solves) == 3  # the kept batch's, one per instant


def test_recordings_keep_the_states_and_estimates():
    started = [_start("auv", "flatness-dob", "bias", tr) for tr in (2, 3)]
    runs = _batched(started, keep_states=True)
    single = _single(_start("auv", "flatness-dob", "bias", 3))
    for name in ("x13", "x46", "x46_star", "x46_star_dot"):
        assert np.array_equal(getattr(runs[1], name), getattr(single, name)), name
    assert np.array_equal(runs[1].estimates["input_disturbance"], single.estimates["input_disturbance"])


def test_python_callbacks_are_not_batched_and_the_rows_are_the_same():
    from flatloops.plants.native_hydrodynamics import python_reference

    cases = matrix(["auv"], ["flatness"], ["nominal", "disturbance"], [1, 2], 1)
    with python_reference():
        started = [_start("auv", "flatness", "nominal", tr) for tr in (1, 2)]
        assert not batchable([s.case.plant for s in started])
        for s in started:
            s.case.plant.close()
        rows = run_rows(cases, 1.0, case_arguments, min_copies=2)
    strip = without_timing
    assert [strip(r) for r in rows] == [strip(run_row(c, 1.0)) for c in cases]


def test_rows_of_a_batch_are_the_rows_of_single_runs_including_errors():
    cases = matrix(["arm"], ["flatness", "ctc"], ["nominal", "noise", "slow"], [1, 2], 2)
    cases.append({"system": "arm", "controller": "flatness", "scenario": "nominal", "trajectory": 9,
                  "seed": 0})
    rows = run_rows(cases, 3.5, case_arguments, min_copies=2)
    strip = without_timing
    assert [strip(r) for r in rows] == [strip(run_row(c, 3.5)) for c in cases]
    assert rows[-1]["status"] == "error" and "9" in rows[-1]["failure"]
    assert all(r["wall_time"] > 0 for r in rows)


def test_plan_puts_each_case_in_one_task_of_one_kind_within_the_memory_bound():
    cases = matrix(["arm", "auv"], list(CONTROLLERS.keys()), ["nominal", "mismatch", "noise", "slow"],
                   list(range(1, 9)), 3)
    tasks = plan(cases, None, case_conditions)
    assert sorted(map(str, (c for t in tasks for c in t))) == sorted(map(str, cases))
    for task in tasks:
        kinds = {(c["system"], c["controller"], case_conditions(c).rate, case_conditions(c).delay)
                 for c in task}
        assert len(kinds) == 1
        system = SYSTEMS.get(task[0]["system"])
        rate = case_conditions(task[0]).rate or 1000.0
        assert len(task) <= copies_per_task(round(system.duration * rate), system.n)
    auv = [t for t in tasks if t[0]["system"] == "auv" and case_conditions(t[0]).rate is None]
    assert tasks[0] in auv  # the costliest first


@pytest.mark.parametrize("system", SYSTEM_NAMES)
def test_the_constraint_stage_is_skipped_only_where_it_cannot_act_and_changes_no_bit(system):
    import mujoco

    from flatloops.plants.base import constraint_free

    flag = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    with SYSTEMS.get(system).make_plant() as plant:
        skipped = bool(plant.model.opt.disableflags & flag)
        assert skipped == (system not in ("ur5", "panda"))  # the robots have joint limits
        assert constraint_free(plant.model) == skipped
    runs = []
    for keep in (False, True):
        started = _start(system, "flatness", "disturbance", 3, duration=0.5)
        if keep:
            started.case.plant.model.opt.disableflags &= ~flag
        runs.append(_single(started))
    _assert_same_run(runs[0], runs[1], system)


def test_a_model_that_can_collide_or_is_limited_keeps_its_constraint_stage():
    import mujoco

    from flatloops.plants.base import constraint_free

    base = '<mujoco><option><flag contact="{c}"/></option><worldbody><body><joint type="hinge" {j}/>' \
           '<geom size="0.1" {g}/></body></worldbody></mujoco>'
    free = base.format(c="enable", j='limited="false"', g='contype="0" conaffinity="0"')
    assert constraint_free(mujoco.MjModel.from_xml_string(free))
    for c, j, g in (("enable", 'limited="false"', 'contype="1" conaffinity="1"'),
                    ("enable", 'limited="true" range="-1 1"', 'contype="0" conaffinity="0"'),
                    ("enable", 'limited="false" frictionloss="0.1"', 'contype="0" conaffinity="0"')):
        assert not constraint_free(mujoco.MjModel.from_xml_string(base.format(c=c, j=j, g=g))), (j, g)
    off = base.format(c="disable", j='limited="false"', g='contype="1" conaffinity="1"')
    assert constraint_free(mujoco.MjModel.from_xml_string(off))  # contacts disabled: no contact


def test_copies_on_equal_models_share_one_and_only_those():
    from flatloops.runner.batch_models import shared_models

    plants = [_start("auv", "flatness", scenario, 3).case.plant for scenario in
              ("nominal", "noise", "mismatch", "nominal", "saturation")]
    try:
        models = shared_models([p.model for p in plants])
        assert models[0] is plants[0].model and models[1] is plants[0].model and models[3] is plants[0].model
        assert models[2] is plants[2].model and models[4] is plants[4].model  # other models: their own
        plants[3].model.body_mass[1] += 1e-12  # one bit of one mass: no longer the same model
        assert shared_models([p.model for p in plants])[3] is plants[3].model
    finally:
        for p in plants:
            p.close()


def _step_on(models_plan, models, states, controls):
    """qpos, qvel of copies on ``models`` stepped with ``controls`` (steps, copies, nu) in a
    batch loaded from ``models_plan`` (a BatchModels) or, for None, with a model per copy."""
    import mujoco.batch

    from flatloops.runner.batch_models import BatchModels

    plan = models_plan or BatchModels(models[0], list(models))
    batch = mujoco.batch.Batch(plan.base, len(models), nthread=1, persistent=False)
    plan.load(batch)
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    for i, (q, v) in enumerate(states):
        qpos[i], qvel[i] = q, v
    batch.forward()
    for u in controls:
        ctrl[:] = u
        batch.step()
    return qpos.copy(), qvel.copy()


@pytest.mark.parametrize(("system", "options", "kind"), [
    ("arm", [{"payload_mass": m} for m in (0.05, 0.2, 0.2, 0.45)], "expanded"),
    ("flexarm", [{"stiffness_scale": s} for s in (0.5, 1.0, 2.0)], "expanded"),
    ("arm", [{"ctrl_limits": c} for c in (None, 5.0, 9.0)], "expanded"),
    ("auv", [{}, *[{"params": p} for p in ("mismatch",)]], "expanded"),
    ("ur5", [{"payload_mass": m} for m in (0.1, 0.3)], "per copy"),
    ("arm", [{}, {}, {}], "one"),
])
def test_a_batch_steps_copies_on_one_model_where_theirs_differ_only_in_expandable_fields(system, options,
                                                                                         kind):
    """batch_models: copies on equal models share one; models that differ only in fields MuJoCo
    can expand (a payload's mass and what MuJoCo derives from it, spring stiffness, actuator
    limits, the AUV's hydrodynamic parameters that its C callback reads from the model) run on
    one model with those fields per copy; the UR5's payload (its statistics differ while its
    joint limits keep the constraint stage) keeps a model per copy. Each way steps bitwise as a
    model per copy does (random inputs, 300 steps, the AUV's C hydrodynamics in the loop)."""
    from flatloops.runner.batch_models import batch_models
    from flatloops.scenarios import _auv_mismatch

    made = SYSTEMS.get(system)
    plants = []
    for o in options:
        o = dict(o)
        if o.get("params") == "mismatch":
            o["params"] = _auv_mismatch()
        plants.append(made.plant(None, **o))
    try:
        models = [p.model for p in plants]
        plan = batch_models(models)
        got = "expanded" if plan.expanded else ("per copy" if plan.models is not None else "one")
        assert got == kind, (got, list(plan.expanded))
        states = [(np.asarray(p.model.qpos0).copy(), np.zeros(p.model.nv)) for p in plants]
        rng = np.random.default_rng(2)
        controls = rng.normal(size=(300, len(plants), models[0].nu)) * 3
        want = _step_on(None, models, states, controls)
        have = _step_on(plan, models, states, controls)
        assert all(np.array_equal(a, b) for a, b in zip(have, want, strict=True))
        assert np.all(np.isfinite(want[0])) and not np.array_equal(want[0][0], states[0][0])  # it moved
    finally:
        for p in plants:
            p.close()


def test_models_that_differ_beyond_expandable_fields_keep_a_model_each():
    """A difference no expandable field carries (a body's name) leaves each copy its model; so
    does a mass, whose statistics (stat.meanmass, not expandable) the constraint solver may read,
    unless the constraint stage is off."""
    import mujoco

    from flatloops.runner.batch_models import batch_models

    xml = """<mujoco><worldbody><body name="{name}"><joint name="j" type="hinge"/>
             <geom size=".1" mass="{mass}"/></body></worldbody>
             <actuator><motor joint="j"/></actuator></mujoco>"""
    named = [mujoco.MjModel.from_xml_string(xml.format(name=n, mass=1)) for n in ("a", "b")]
    plan = batch_models(named)
    assert plan.models is not None and not plan.expanded
    massed = [mujoco.MjModel.from_xml_string(xml.format(name="a", mass=m)) for m in (1, 2)]
    plan = batch_models(massed)
    assert plan.models is not None and not plan.expanded  # the constraint stage runs
    for m in massed:
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    plan = batch_models(massed)
    assert plan.models is None and "body_mass" in plan.expanded
    assert plan.expanded["body_mass"][:, 1].tolist() == [1.0, 2.0]


@pytest.mark.parametrize("system", ["arm", "ur5", "panda"])
def test_the_flatness_rows_step_is_bitwise_its_columns_step(system):
    """``ColumnBatch.rows_step`` (flatness on a manipulator: the two-stage loops on the
    episode's rows, then Pinocchio's RNEA) gives the columns step's input, x46* and V bit for bit
    on random states, references and per-copy gains over nine decades (NaN and inf too); a
    subclass of the law, and a law with state, get none."""
    from flatloops.controllers.integral import IntegralSuccessiveLoops

    rng = np.random.default_rng(3)
    for copies in (1, 7, 64):
        started = [start_case(system, 1 + i % 8, 0.1, k1=float(rng.uniform(1, 9))) for i in range(copies)]
        for s in started:
            s.case.plant.close()
        batch = ColumnBatch([s.law for s in started])
        rows_step = batch.rows_step()
        assert rows_step is not None
        n = started[0].law.model.n
        for trial in range(4):
            scale = 10.0 ** rng.uniform(-3, 6)
            x13, x46, p, v, a = (rng.normal(size=(copies, n)) * scale for _ in range(5))
            if trial == 0:
                x13[0, 1], x46[-1, 0], v[0, 2] = np.nan, np.inf, -np.inf
            with np.errstate(invalid="ignore", over="ignore"):
                want = batch.step(0.0, x13, x46, Reference(p, v, a))
                u, star, lyapunov = rows_step(x13, x46, p, v, a)
            for name, got, expected in (("u", u, want.u), ("x46*", star, want.x46_star),
                                        ("V", lyapunov, want.lyapunov)):
                assert got.shape == expected.shape and np.array_equal(got, expected, equal_nan=True), \
                    (system, copies, trial, name)
    integral = [start_case(system, 3, 0.1, controller="flatness-i") for _ in range(2)]
    for s in integral:
        s.case.plant.close()
    assert isinstance(integral[0].law, IntegralSuccessiveLoops)
    assert ColumnBatch([s.law for s in integral]).rows_step() is None


def test_a_batch_takes_the_rows_step_and_leaves_it_where_it_raises(monkeypatch):
    """A plain batch of flatness arm copies steps through the rows step (and is the single
    runs); a rows step that raises from an instant on hands that instant and the rest to the
    columns loop, with the same runs."""
    from flatloops.models import PinocchioArm

    def started():
        return [_start("arm", "flatness", "nominal", tr) for tr in (1, 2, 3, 4)]

    calls = {"rows": 0}
    real = PinocchioArm.rows_loops

    def counted(self, *args):
        calls["rows"] += 1
        return real(self, *args)

    monkeypatch.setattr(PinocchioArm, "rows_loops", counted)
    counts: dict = {}
    runs = _batched(started(), counts)
    steps = len(runs[0].t)
    assert calls["rows"] == steps + 1 and counts["vectorised"] == steps  # one probe, then each instant
    for tr, run, alone in zip((1, 2, 3, 4), runs, started(), strict=True):
        _assert_same_run(run, _single(alone), f"trajectory {tr}")

    def raises_late(self, x13, x46, *args):
        if calls["rows"] > 300:
            raise RuntimeError("rows step fails")
        return counted(self, x13, x46, *args)

    calls["rows"] = 0
    monkeypatch.setattr(PinocchioArm, "rows_loops", raises_late)
    counts = {}
    runs = _batched(started(), counts)
    assert [r.status for r in runs] == ["ok"] * 4 and counts["vectorised"] == steps
    for tr, run, alone in zip((1, 2, 3, 4), runs, started(), strict=True):
        _assert_same_run(run, _single(alone), f"trajectory {tr} after the fallback")
