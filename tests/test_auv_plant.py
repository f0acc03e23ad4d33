"""The MuJoCo AUV against an independent integration of Eq. 47, and its open-loop physics."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from flatloops.errors import FlatloopsError, InvalidParameter
from flatloops.parameters.auv import BLUEROV2_HEAVY, AUVParameters
from flatloops.plants import AUVPlant, callbacks
from flatloops.plants.hydrodynamics import HeaveParameters

P = BLUEROV2_HEAVY
INPUT_PERIOD = 0.25  # [s] piecewise-constant thrust
DURATION = 10.0  # [s]


def eq47(s, f):
    """Paper Eq. 47 (typos corrected), written here independently of flatloops."""
    x, y, psi, u, v, r = s
    fu, fv, fr = f
    return (
        u * math.cos(psi) - v * math.sin(psi),
        u * math.sin(psi) + v * math.cos(psi),
        r,
        (P.Mv * v * r - P.Xu * u - P.Du * u * abs(u) + fu) / P.Mu,
        (-P.Mu * u * r - P.Yv * v - P.Dv * v * abs(v) + fv) / P.Mv,
        ((P.Mu - P.Mv) * u * v - P.Nr * r - P.Dr * r * abs(r) + fr) / P.Mr,
    )


def rk4(s, f, h, steps):
    s = list(s)
    for _ in range(steps):
        k1 = eq47(s, f)
        k2 = eq47([a + h / 2 * b for a, b in zip(s, k1, strict=True)], f)
        k3 = eq47([a + h / 2 * b for a, b in zip(s, k2, strict=True)], f)
        k4 = eq47([a + h * b for a, b in zip(s, k3, strict=True)], f)
        s = [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(s, k1, k2, k3, k4, strict=True)]
    return s


@pytest.fixture(scope="module")
def thrust_sequence():
    """Piecewise-constant thrust exciting surge, sway and yaw together."""
    rng = np.random.default_rng(47)
    n = round(DURATION / INPUT_PERIOD)
    return rng.uniform([-40, -40, -1.5], [40, 40, 1.5], size=(n, 3))


S0 = np.array([0.3, -0.2, 0.5, 0.4, -0.3, 0.2])  # x, y, psi, u, v, r


@pytest.fixture(scope="module")
def independent(thrust_sequence):
    """Fixed-step RK4 of Eq. 47, 250 substeps (1 ms) per input interval... times 10 (0.1 ms)."""
    states, s = [], list(S0)
    for f in thrust_sequence:
        s = rk4(s, f, INPUT_PERIOD / 2500, 2500)
        states.append(s)
    return np.array(states)


def mujoco_run(thrust_sequence, **plant_options):
    with AUVPlant(**plant_options) as plant:
        plant.reset(S0[:3], S0[3:])
        substeps = round(INPUT_PERIOD / plant.timestep)
        states = []
        for f in thrust_sequence:
            plant.actuate(f)
            plant.step(substeps)
            states.append(np.concatenate(plant.measure()))
        return np.array(states), plant.depth


def test_mujoco_plant_obeys_eq47(thrust_sequence, independent):
    states, depth = mujoco_run(thrust_sequence)
    assert abs(P.Mu - P.Mv) > 0.5  # the Munk moment is in play
    assert np.ptp(states[:, 3:], axis=0).min() > 0.1  # surge, sway and yaw all moved
    assert np.abs(states - independent).max() < 1e-6
    assert depth == pytest.approx(5.0, abs=1e-9)


def test_without_the_callback_the_comparison_fails(thrust_sequence, independent):
    states, _ = mujoco_run(thrust_sequence, hydrodynamics=False)
    assert np.abs(states - independent).max() > 1e-2


def test_surge_decelerates_as_the_damping_predicts():
    """No thrust, u(0) = 1 m/s: Mu u' = -Xu u - Du u|u| has the closed form below."""
    with AUVPlant() as plant:
        plant.reset(np.zeros(3), np.array([1.0, 0.0, 0.0]))
        times, speeds = [], []
        for k in range(1, 11):
            plant.step(500)
            times.append(0.5 * k)
            speeds.append(plant.measure()[1])
    t, u0 = np.array(times), 1.0
    a, b = P.Xu / P.Mu, P.Du / P.Mu
    expected = a * u0 / ((a + b * u0) * np.exp(a * t) - b * u0)
    speeds = np.array(speeds)
    np.testing.assert_allclose(speeds[:, 0], expected, rtol=1e-8)
    np.testing.assert_allclose(speeds[:, 1:], 0.0, atol=1e-12)


def test_holds_depth_with_buoyancy_and_sinks_without():
    with AUVPlant() as plant:
        plant.reset(np.zeros(3), np.zeros(3))
        plant.step(60_000)
        assert plant.depth == pytest.approx(5.0, abs=1e-9)
    heave = HeaveParameters()
    with AUVPlant(buoyancy=False) as plant:
        plant.reset(np.zeros(3), np.zeros(3))
        plant.step(60_000)
        sink_rate = -plant.data.qvel[2]
        assert plant.depth > 5.0 + 30.0
    # terminal velocity: weight = Zw w + Zww w^2
    weight = 13.5 * 9.81
    terminal = (-heave.Zw + math.sqrt(heave.Zw**2 + 4 * heave.Zww * weight)) / (2 * heave.Zww)
    assert sink_rate == pytest.approx(terminal, rel=1e-6)


def test_model_acceleration_equals_mujoco_qacc():
    """The controller's model (f + g u) and MuJoCo's qacc agree when parameters agree."""
    from flatloops.models import AUVModel

    model = AUVModel(P)
    rng = np.random.default_rng(3)
    with AUVPlant() as plant:
        for _ in range(5):
            x13, x46, u = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 20
            plant.reset(x13, x46)
            plant.actuate(u)
            mujoco.mj_forward(plant.model, plant.data)
            c, s = math.cos(x13[2]), math.sin(x13[2])
            ax, ay, _, dr = plant.data.qacc
            r = x46[2]
            # world acceleration back to body-frame nu' (minus the rotation of the frame)
            du = c * ax + s * ay + r * x46[1]
            dv = -s * ax + c * ay - r * x46[0]
            expected = model.drift(x13, x46) + model.input_gain(x13, x46) @ u
            np.testing.assert_allclose([du, dv, dr], expected, atol=1e-10)
            np.testing.assert_allclose(model.input_for(x13, x46, expected), u, atol=1e-10)


def test_callback_is_per_model_and_removed_on_close():
    assert callbacks.registered() == 0 and mujoco.get_mjcb_passive() is None
    a, b = AUVPlant(), AUVPlant(buoyancy=False)
    assert callbacks.registered() == 2
    for plant in (a, b):
        plant.reset(np.zeros(3), np.zeros(3))
        plant.step(1000)
    assert a.depth == pytest.approx(5.0, abs=1e-9) and b.depth > 5.1  # each its own callback
    a.close()
    b.close()
    b.close()
    assert callbacks.registered() == 0 and mujoco.get_mjcb_passive() is None


def test_refuses_a_foreign_passive_callback():
    mujoco.set_mjcb_passive(lambda m, d: None)
    try:
        with pytest.raises(FlatloopsError, match="held by code outside flatloops"):
            AUVPlant()
    finally:
        mujoco.set_mjcb_passive(None)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"Mu": 0.0}, "Mu must be > 0 [kg] (an inertia), got 0"),
        ({"Mr": -0.5}, "Mr must be > 0 [kg m^2] (an inertia), got -0.5"),
        ({"Dv": -1.0}, "Dv must be >= 0 [kg/m] (damping takes energy out), got -1"),
        ({"Xu": float("inf")}, "Xu must be a finite number [kg/s], got inf"),
    ],
)
def test_meaningless_parameters_are_refused(change, message):
    values = {**BLUEROV2_HEAVY.__dict__, **change}
    with pytest.raises(InvalidParameter) as info:
        AUVParameters(**values)
    assert str(info.value) == message


def test_negative_added_mass_is_refused():
    with pytest.raises(InvalidParameter) as info:
        AUVPlant(params=BLUEROV2_HEAVY.scaled(Mv=0.5))
    assert str(info.value) == ("Mv = 10.3103 is below the hull's rigid-body value 13.5: "
                               "added mass cannot be negative")
    assert callbacks.registered() == 0
