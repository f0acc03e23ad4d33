"""setup.reference: the whole reference of a run, for controllers that plan; bitwise the samples
step receives at every control instant, analytic in between, on every system and on the
batched path; a planning controller runs through the command line, the suite and evaluate."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from conftest import run_bench
from flatloops.controllers import resolve
from flatloops.errors import InvalidParameter
from flatloops.runner.case import run_case, start_case
from flatloops.systems import SYSTEMS

PLANNER = textwrap.dedent('''
    from flatloops.controllers import SuccessiveLoops
    from flatloops.trajectories import Reference


    class MeanAcceleration(SuccessiveLoops):
        """Successive loops whose feed-forward is the mean reference acceleration over the hold
        interval [t, t + T], from the reference one period ahead."""
        name = "mean-acceleration"
        columns = False

        def step(self, t, x13, x46, ref):
            period = self.setup.system.control_period
            if t + period <= self.setup.reference.duration:
                ahead = self.setup.reference(t + period)
                ref = Reference(ref.p, ref.v, (ahead.v - ref.v) / period)
            return super().step(t, x13, x46, ref)
''')


class Recorder:
    """The system's flatness law, recording what step receives beside what the preview says."""

    seen: list = []

    def __init__(self, setup):
        self.setup, self.law = setup, resolve("flatness").factory(setup)

    def step(self, t, x13, x46, ref):
        Recorder.seen.append((t, ref, self.setup.reference(t)))
        return self.law.step(t, x13, x46, ref)


def _equal(a, b) -> bool:
    return type(a) is type(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("system", list(SYSTEMS.keys()))
def test_the_preview_is_bitwise_what_step_receives_at_every_instant(system):
    Recorder.seen = []
    result = run_case(system, 3, 0.3, controller=Recorder, scenarios=("noise",))
    assert result.run.status == "ok" and len(Recorder.seen) == len(result.run.t)
    assert all(_equal(ref, preview) for _, ref, preview in Recorder.seen)
    started = start_case(system, 3, 0.3, controller=Recorder)
    preview, t = started.law.setup.reference, started.case.t
    whole = preview(t)  # an array of times: the run's own samples, stacked
    assert all(np.array_equal(mine, theirs)
               for mine, theirs in zip(whole, started.case.reference, strict=True))
    between = t[:-1] + 0.37 / 1000.0  # off the instants: the trajectory's own formulas
    analytic = started.case.trajectory.sample(between)
    assert all(np.array_equal(a, b) for a, b in zip(preview(between), analytic, strict=True))
    mixed = np.array([t[5], between[5], t[7]])
    got = preview(mixed)
    assert np.array_equal(got.p[0], whole.p[5]) and np.array_equal(got.p[2], whole.p[7])
    assert np.array_equal(got.p[1], analytic.p[5])
    assert preview.duration == pytest.approx(0.3) and preview(0.3).p.shape == (SYSTEMS.get(system).n,)
    started.case.plant.close()


def test_the_batched_path_gives_each_copy_its_own_preview():
    from flatloops.runner.batch_rows import simulate_started

    Recorder.seen = []
    started = [start_case("arm", n, 0.2, controller=Recorder) for n in (1, 2, 3, 4)]
    simulate_started(started)
    assert len(Recorder.seen) == 4 * 201 and all(_equal(ref, preview) for _, ref, preview in Recorder.seen)


def test_the_preview_refuses_times_outside_the_run():
    started = start_case("auv", 2, 1.0)
    preview = started.law.setup.reference
    for bad in (-0.001, 1.0001, float("nan")):
        with pytest.raises(InvalidParameter, match="outside the run, \\[0, 1\\] s"):
            preview(bad)
    with pytest.raises(InvalidParameter, match="1-D array"):
        preview(np.zeros((2, 2)))
    started.case.plant.close()


def test_a_setup_outside_a_run_previews_its_start():
    from flatloops.controllers import Setup

    setup = Setup.of("arm")
    assert _equal(setup.reference(12.5), setup.reference_start) and setup.reference.duration == float("inf")


def test_a_planning_controller_runs_through_the_cli_the_suite_and_evaluate(tmp_path, monkeypatch):
    from flatloops.runner.evaluation import evaluate

    (tmp_path / "planner.py").write_text(PLANNER)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    single = run_bench("arm", "--traj", "3", "--duration", "4", "--rate", "100", "--controller",
                       "planner:MeanAcceleration", "--no-record", cwd=tmp_path)
    assert single.returncode == 0, single.stderr
    stem = "arm-traj3-mean-acceleration-nominal-d4s-100hz"
    planned = json.loads((tmp_path / "runs" / f"{stem}.json").read_text())
    suite = run_bench("suite", "--systems", "arm", "--controllers", "flatness,planner:MeanAcceleration",
                      "--scenarios", "nominal", "--trajs", "3", "--duration", "4", "--out", "s", cwd=tmp_path)
    assert suite.returncode == 0, suite.stderr
    from planner import MeanAcceleration

    (row,) = evaluate(MeanAcceleration, trajectories=[3], duration=4.0, rate=100)
    assert row["metrics"] == planned["metrics"]
    # it plans with the preview, and planning pays: the hold's mean acceleration tracks better
    # than the sample at t under the zero-order hold (0.00243 against 0.00280 rad at 100 Hz)
    (plain,) = evaluate("flatness", trajectories=[3], duration=4.0, rate=100)
    assert row["metrics"]["rms_e13"] < 0.95 * plain["metrics"]["rms_e13"]
