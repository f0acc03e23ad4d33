"""What a controller costs: every row's ``compute``, single and batched, against laws whose cost
is known (one that busy-waits a set time, one that sleeps past its period), solver reports
counted exactly, and the fields absent from the bitwise comparisons."""

from __future__ import annotations

import time

import numpy as np
import pytest

from flatloops.controllers import SuccessiveLoops
from flatloops.runner.case import run_case
from flatloops.runner.evaluation import evaluate, matrix, run_row, run_rows
from flatloops.runner.results import compute_columns
from flatloops.util.compute_time import TIMING_FIELDS, SolverReport, real_time, summary, without_timing

BUSY = 300e-6  # [s] the busy law's time per step
SLEEP = 1.5e-3  # [s] the sleeping law's, over the 1 ms period


class Busy(SuccessiveLoops):
    """The flatness law, spinning for BUSY seconds of wall time at every step."""

    name = "busy"

    def step(self, t, x13, x46, ref):
        until = time.perf_counter() + BUSY
        while time.perf_counter() < until:
            pass
        return super().step(t, x13, x46, ref)


class Sleeper(SuccessiveLoops):
    """The flatness law, sleeping SLEEP seconds at every step (wall time, almost no CPU)."""

    name = "sleeper"

    def step(self, t, x13, x46, ref):
        time.sleep(SLEEP)
        return super().step(t, x13, x46, ref)


class Solving(SuccessiveLoops):
    """The flatness law reporting a solve at every step: k % 4 iterations, every fifth 'max_iter'."""

    name = "solving"

    def __init__(self, setup):
        super().__init__(setup)
        self.k = 0

    def step(self, t, x13, x46, ref):
        k, self.k = self.k, self.k + 1
        out = super().step(t, x13, x46, ref)
        return out._replace(solver=SolverReport(k % 4, "max_iter" if k % 5 == 0 else "converged"))


def _plausible(compute: dict, steps: int) -> None:
    assert compute["steps"] == steps
    for clock in ("wall", "cpu"):
        assert 0 <= compute[f"{clock}_median"] <= compute[f"{clock}_p99"] <= compute[f"{clock}_max"]
    for stat in ("median", "p99", "max"):
        assert compute[f"cpu_{stat}"] <= compute[f"wall_{stat}"]
    assert compute["first_cpu"] <= compute["first_wall"]
    assert 0.0 <= compute["over_period"] <= 1.0


def test_every_step_is_timed_cpu_within_wall_and_the_row_summarises_it():
    result = run_case("arm", 3, duration=0.5)
    times = result.run.compute
    assert times is not None and len(times.wall) == len(result.run.t) == 501
    assert np.isfinite(times.wall).all() and np.isfinite(times.cpu).all()
    assert (times.cpu <= times.wall).all()  # the CPU clock is read inside the wall clock
    compute = summary(times, result.run.period)
    _plausible(compute, 501)
    rest = times.wall[1:]
    assert compute["wall_median"] == np.median(rest) and compute["wall_max"] == rest.max()
    assert compute["first_wall"] == times.wall[0] and compute["period"] == 1e-3
    assert compute["amortised"] is False and "solver" not in compute


def test_a_law_that_busy_waits_costs_at_least_its_wait_in_wall_and_cpu_time():
    row = run_row({"system": "arm", "controller": "x", "scenario": "nominal", "trajectory": 3, "seed": 0},
                  duration=0.1, controller=Busy)
    compute = row["compute"]
    _plausible(compute, 101)
    assert compute["wall_median"] >= BUSY
    assert compute["wall_median"] < 20 * BUSY  # the law's own time, not the physics'
    assert compute["over_period"] < 0.5 and real_time(compute) in (True, False)


def test_a_law_that_sleeps_past_its_period_is_over_it_at_every_step_and_not_real_time():
    row = run_row({"system": "arm", "controller": "x", "scenario": "nominal", "trajectory": 3, "seed": 0},
                  duration=0.05, controller=Sleeper)
    compute = row["compute"]
    _plausible(compute, 51)
    assert compute["wall_median"] >= SLEEP and compute["over_period"] == 1.0
    assert real_time(compute) is False
    assert compute["cpu_median"] < 0.5 * compute["wall_median"]  # sleeping takes no CPU


def test_solver_reports_are_counted_exactly_single_and_batched():
    steps = 201  # 0.2 s at 1 kHz
    want_status = {"max_iter": len(range(0, steps, 5)), "converged": steps - len(range(0, steps, 5))}
    want_iterations = [k % 4 for k in range(steps)]
    single = run_row({"system": "arm", "controller": "x", "scenario": "nominal", "trajectory": 3, "seed": 0},
                     duration=0.2, controller=Solving)
    batched = evaluate(Solving, "arm", trajectories=[1, 2, 3, 4], duration=0.2)
    for row in [single, *batched]:
        solver = row["compute"]["solver"]
        assert solver["status"] == want_status
        assert solver["iterations_total"] == sum(want_iterations)
        assert solver["iterations_max"] == 3 and solver["iterations_median"] == np.median(want_iterations)
        assert row["compute"]["amortised"] is False  # stepped copy by copy
    columns = compute_columns(single["compute"])
    assert columns["compute_solver_iterations_total"] == sum(want_iterations)
    assert columns["compute_solver_status"] == '{"converged": 160, "max_iter": 41}'


def test_batched_rows_time_a_vectorised_law_as_amortised_and_a_looped_one_copy_by_copy():
    cases = matrix(["arm"], ["flatness"], ["nominal"], [1, 2, 3, 4, 5], 1)
    batched = run_rows(cases, duration=0.2)
    alone = [run_row(c, duration=0.2) for c in cases]
    for b, a in zip(batched, alone, strict=True):
        assert without_timing(b) == without_timing(a)  # every other field, bitwise
        _plausible(b["compute"], 201)
        assert b["compute"]["amortised"] is True and a["compute"]["amortised"] is False
    looped = evaluate(Sleeper, "arm", trajectories=[1, 2, 3, 4], duration=0.02)
    for row in looped:
        assert row["compute"]["amortised"] is False and row["compute"]["wall_median"] >= SLEEP


def test_timing_fields_are_the_machine_s_and_nothing_else_differs_between_two_runs():
    case = {"system": "auv", "controller": "flatness", "scenario": "noise", "trajectory": 2, "seed": 1}
    first, second = run_row(case, duration=0.5), run_row(case, duration=0.5)
    assert set(TIMING_FIELDS) <= set(first)
    assert without_timing(first) == without_timing(second)
    assert first["compute"] != second["compute"]  # measured, not derived from the case


def test_a_run_that_cannot_start_has_no_compute_times():
    row = run_row({"system": "arm", "controller": "flatness", "scenario": "nominal", "trajectory": 3,
                   "seed": 0, "params": {"nonsense": 1.0}}, duration=0.1)
    assert row["status"] == "error" and row["compute"] is None


@pytest.mark.parametrize("empty", [None])
def test_summary_of_no_times_is_none(empty):
    assert summary(empty, 1e-3) is None and real_time(None) is None


def test_copies_timed_only_by_shared_calls_share_one_log_and_one_summary():
    """A batch's log: copies every one of whose times is a share of calls that served all
    copies get one read-only object, summarised once; a copy also timed alone, or one with
    solver reports, gets its own; every summary equals one computed afresh from plain arrays."""
    from flatloops.util.compute_time import ComputeLog, StepTimes

    rng = np.random.default_rng(5)
    log = ComputeLog(50, copies=4)
    for k in range(40):
        if k == 30:  # copy 2 stepped alone here (the others too: a copy ended)
            for i in range(4):
                log.wall[i, k], log.cpu[i, k] = 1e-4 * (i + 1), 0.5e-4 * (i + 1)
        else:
            w = rng.uniform(1e-5, 1e-3)
            log.share(k, np.arange(4), w, 0.5 * w)
    log.solved(3, SolverReport(7, "converged"), copy=3)
    times = [log.of(i, 40) for i in range(4)]
    assert times[0] is not times[1]  # both were timed alone at instant 30
    log2 = ComputeLog(50, copies=3)
    for k in range(40):
        log2.share(k, np.arange(3), 2e-4 + 1e-6 * k, 1e-4)
    shared = [log2.of(i, 40) for i in range(3)]
    assert shared[0] is shared[1] is shared[2] and not shared[0].wall.flags.writeable
    assert log2.of(0, 20) is not shared[0] and len(log2.of(0, 20).wall) == 20
    for t in times + shared:
        fresh = StepTimes(*(np.array(a) for a in t[:3]), dict(t.statuses), t.amortised)
        assert summary(t, 1e-3) == summary(fresh, 1e-3)
    assert summary(times[3], 1e-3)["solver"]["iterations_total"] == 7
    first = summary(shared[0], 1e-3)
    first["wall_median"] = -1.0  # a caller's change to its row does not reach the next copy's
    median = 2e-4 + 1e-6 * 20  # of k = 1..39: the first step apart
    assert summary(shared[1], 1e-3)["wall_median"] == pytest.approx(median)
