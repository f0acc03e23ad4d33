"""The elastic arm's baselines: each runs through the registry and tracks; where each stands
against the four-stage successive loops; a rigid law at the flatness gains diverges."""

from __future__ import annotations

import pytest

from flatloops.runner.case import run_case

BASELINES = ["rigid-ctc", "composite", "flat-ff-pd"]


@pytest.fixture(scope="module")
def soft_runs():
    return {c: run_case("flexarm", 2, duration=5.0, controller=c).metrics for c in ["flatness", *BASELINES]}


@pytest.mark.parametrize("controller", BASELINES)
def test_each_baseline_tracks_the_slow_reference(soft_runs, controller):
    m = soft_runs[controller]
    assert m.status == "ok" and m.rms_e13 < 0.01
    assert m.rms_e46 is None and m.V_floor is None  # no virtual control, no V: absent, not invented


def test_the_four_stage_loops_beat_every_baseline_on_the_soft_arm(soft_runs):
    flat = soft_runs["flatness"].rms_e13
    for controller in BASELINES:  # measured: 12x (composite) to 110x (flat-ff-pd)
        assert soft_runs[controller].rms_e13 > 10 * flat, controller


def test_a_rigid_law_at_the_flatness_gains_diverges():
    """Motor-side computed torque with the outer gains 20/s, above the springs' 2.3 Hz mode."""
    from flatloops.controllers.elastic import RigidComputedTorque

    class FullGains(RigidComputedTorque):
        GAIN_FRACTION = 1.0

    assert run_case("flexarm", 2, duration=2.0, controller=FullGains).run.status == "diverged"


@pytest.mark.parametrize("controller", BASELINES)
def test_baselines_refuse_a_rigid_system(controller):
    from flatloops.errors import InvalidParameter

    with pytest.raises(InvalidParameter, match="supports flexarm, flexarm-stiff, not 'arm'"):
        run_case("arm", 2, duration=0.1, controller=controller)
