"""Scenarios perturb the plant or the loop, never the controller's model; seeds repeat."""

from __future__ import annotations

import numpy as np
import pytest

from flatloops.controllers import Setup, SuccessiveLoops
from flatloops.errors import InvalidParameter, UnknownName
from flatloops.method import Gains
from flatloops.parameters.mjcf import asset_path
from flatloops.runner.case import run_case
from flatloops.runner.sim import Noise, simulate
from flatloops.scenarios import SCENARIOS, compose, parse_scenario, parse_scenario_list
from flatloops.systems import SYSTEMS

PLANT_SCENARIOS = ["mismatch", "disturbance", "saturation"]
#: smallest state deviation [rad or m] from nominal under the nominal control sequence
DEVIATION = 1e-3


def replay(system_name: str, scenario: str, controls: np.ndarray, x0, rate: float) -> np.ndarray:
    """Apply ``controls`` open loop (zero-order hold) to the scenario's plant; the states."""
    system = SYSTEMS.get(system_name)
    with system.make_plant(**compose((scenario,), system_name).plant_options) as plant:
        substeps = plant.set_timestep_for(1.0 / rate)
        plant.reset(*x0)
        states = []
        for u in controls:
            states.append(np.concatenate(plant.measure()))
            plant.actuate(u)
            plant.step(substeps)
        return np.array(states)


@pytest.fixture(scope="module", params=["arm", "auv"])
def nominal(request):
    duration = 4.0 if request.param == "arm" else 12.0
    return request.param, run_case(request.param, 3, duration=duration)


@pytest.mark.parametrize("scenario", PLANT_SCENARIOS)
def test_plant_scenarios_change_the_response_to_the_same_controls(nominal, scenario):
    system, result = nominal
    run = result.run
    x0 = (run.x13[0], run.x46[0])
    base = replay(system, "nominal", run.u[:-1], x0, run.rate)
    np.testing.assert_allclose(base[:, :3], run.x13[:-1], atol=1e-9)  # the replay is faithful
    perturbed = replay(system, scenario, run.u[:-1], x0, run.rate)
    assert np.abs(perturbed - base).max() > DEVIATION


@pytest.mark.parametrize("scenario", list(SCENARIOS.keys()))
@pytest.mark.parametrize("system", ["arm", "auv", "rov"])
def test_the_controllers_model_is_never_perturbed(system, scenario):
    if not SCENARIOS.get(scenario).applies(system):
        pytest.skip(f"{scenario} is not defined for {system}")
    result = run_case(system, 2, duration=0.05, scenarios=(scenario,))
    model, reference = result.law.model, SYSTEMS.get(system).make_model()
    if system == "rov":
        assert model.params == reference.params
        np.testing.assert_array_equal(model.thrust_matrix, reference.thrust_matrix)
    elif system == "arm":
        for mine, theirs in zip(model.pin_model.inertias, reference.pin_model.inertias, strict=True):
            np.testing.assert_array_equal(mine.toDynamicParameters(), theirs.toDynamicParameters())
    else:
        assert model.params == reference.params


def test_slow_runs_at_100_hz_with_a_sample_of_delay():
    slow = run_case("arm", 3, duration=2.0, scenarios=("slow",)).run
    assert slow.rate == 100.0 and slow.substeps == 10
    nominal = run_case("arm", 3, duration=2.0).run
    assert np.abs(slow.x13[-1] - nominal.x13[-1]).max() > DEVIATION


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_noise_reaches_the_controller_with_the_documented_std(system):
    """A spy controller sees the measurement: it differs from the true state by the std the
    scenario documents (within 10 %), and the recorded state is the true one."""
    sys_ = SYSTEMS.get(system)
    conditions = compose(("noise",), system)
    seen = []

    class Spy(SuccessiveLoops):
        def step(self, t, x13, x46, ref):
            seen.append(np.concatenate([x13, x46]))
            return super().step(t, x13, x46, ref)

    with sys_.make_plant() as plant:
        traj = sys_.trajectory(1, plant)
        spy = Spy(Setup.for_model(sys_.make_model(), Gains.of(sys_.k1, sys_.k2, 3)))
        run = simulate(plant, spy, traj, 3.0, 1000.0, noise=Noise(*conditions.noise_std, seed=5))
    difference = np.array(seen) - np.column_stack([run.x13, run.x46])
    expected = np.concatenate(conditions.noise_std)
    np.testing.assert_allclose(difference.std(axis=0), expected, rtol=0.1)
    np.testing.assert_allclose(run.e13, run.x13 - run.x13_ref)  # metrics use the true error


def test_same_seed_same_metrics_bitwise_and_different_seeds_differ():
    a = run_case("arm", 3, duration=3.0, scenarios=("noise",), seed=7).metrics.as_dict()
    b = run_case("arm", 3, duration=3.0, scenarios=("noise",), seed=7).metrics.as_dict()
    c = run_case("arm", 3, duration=3.0, scenarios=("noise",), seed=8).metrics.as_dict()
    assert a == b
    assert a["rms_e13"] != c["rms_e13"]


def test_scenarios_compose_and_refuse_clashes():
    both = compose(("mismatch", "noise", "slow"), "arm")
    assert both.plant_options["payload_mass"] == 0.1 and both.noise_std and both.rate == 100.0
    assert both.random and both.delay == 1
    assert parse_scenario("mismatch+ noise") == ("mismatch", "noise")
    assert parse_scenario_list("nominal, mismatch+noise") == ["nominal", "mismatch+noise"]
    with pytest.raises(InvalidParameter, match="set 'ctrl_limits' twice"):
        compose(("saturation", "saturation"), "auv")
    with pytest.raises(UnknownName, match="unknown scenario 'wind'; known: nominal, mismatch"):
        parse_scenario("wind")


def test_the_payload_adds_its_closed_form_inertia_at_the_wrist():
    """M33 of the perturbed arm = nominal + m L3^2 + 2/5 m r^2 (a sphere at the tip)."""
    import mujoco

    from flatloops.plants.arm import PAYLOAD_RADIUS, perturbed_arm_model
    from flatloops.plants.base import load_model

    def m33(model):
        data = mujoco.MjData(model)
        data.qpos[:] = [0.6, 1.2, -0.9]
        mujoco.mj_forward(model, data)
        full = np.zeros((3, 3))
        mujoco.mj_fullM(model, data, full)
        return full[2, 2]

    nominal = load_model(asset_path("planar_arm.xml"))
    tip = nominal.site_pos[0][0]
    mass = 0.1
    expected = m33(nominal) + mass * tip**2 + 0.4 * mass * PAYLOAD_RADIUS**2
    assert m33(perturbed_arm_model(mass)) == pytest.approx(expected, rel=1e-12)
