"""The real loop (issue 38): friction in the plant against its formula, the actuators against
their closed forms and the published table, the machines' stops, and batched = single runs under
every new scenario."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from flatloops.parameters import t200
from flatloops.parameters.friction import PANDA_GAZ, DryFriction
from flatloops.parameters.robots import ROBOTS
from flatloops.plants import callbacks, native_hydrodynamics
from flatloops.plants.actuators import FrankaTorqueInterface, MotorLag, T200Thrusters, curve, nominal_command
from flatloops.runner.case import prepare_case, start_case
from flatloops.runner.sim import Episode
from flatloops.scenarios import ACTUATORS, FRICTION
from flatloops.systems import SYSTEMS

PANDA_HOME = np.array(ROBOTS["panda"].home)


def _full_mass(plant) -> np.ndarray:
    m = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, plant.data, m)
    return m


@pytest.mark.parametrize("python", [False, True], ids=["C", "Python"])
def test_the_pandas_friction_is_gaz_formula_at_random_states(python):
    """M (qacc_friction - qacc_nominal) = -tau_f(qd) of Gaz et al.'s formula, written out here
    from the paper (independent of the plant's code), to 1e-9 relative."""
    panda = SYSTEMS.get("panda")
    import contextlib

    with (native_hydrodynamics.python_reference() if python else contextlib.nullcontext()):
        plain, rough = panda.plant(), panda.plant(friction=PANDA_GAZ)
    try:
        assert callbacks.is_native(rough.model) is not python
        rng = np.random.default_rng(7)
        phi1, phi2, phi3 = (np.array(p) for p in (PANDA_GAZ.phi1, PANDA_GAZ.phi2, PANDA_GAZ.phi3))
        for _ in range(25):
            q, qd = PANDA_HOME + rng.uniform(-0.3, 0.3, 7), rng.uniform(-2.0, 2.0, 7)
            plain.reset(q, qd)
            rough.reset(q, qd)
            gaz = phi1 / (1 + np.exp(-phi2 * (qd + phi3))) - phi1 / (1 + np.exp(-phi2 * phi3))
            force = _full_mass(plain) @ (rough.data.qacc - plain.data.qacc)
            assert np.allclose(force, -gaz, rtol=1e-9, atol=0), (force, -gaz)
    finally:
        rough.close()


def test_the_c_friction_callback_steps_bitwise_as_the_python_one():
    panda = SYSTEMS.get("panda")
    c_plant = panda.plant(friction=PANDA_GAZ)
    with native_hydrodynamics.python_reference():
        py_plant = panda.plant(friction=PANDA_GAZ)
    try:
        for plant in (c_plant, py_plant):
            plant.reset(PANDA_HOME, np.full(7, 0.4))
            plant.actuate(np.full(7, 0.5))
            plant.step(200)
        assert np.array_equal(c_plant.data.qpos, py_plant.data.qpos)
        assert np.array_equal(c_plant.data.qvel, py_plant.data.qvel)
    finally:
        c_plant.close()
        py_plant.close()


@pytest.mark.parametrize("system", ["arm", "ur5", "flexarm"])
def test_a_joint_at_rest_holds_below_its_dry_friction_and_slips_above(system):
    """Each joint alone, at rest, under a torque of 0.8 of its Coulomb level: it stays (below 1
    mrad after 0.5 s: MuJoCo's soft constraint creeps a little); at 1.5 of it: it moves (more than
    10 mrad). The UR5 without gravity, the elastic arm's friction on its rotors."""
    sys_ = SYSTEMS.get(system)
    friction = FRICTION[system]
    plant = sys_.plant(friction=friction)
    plant.model.opt.gravity[:] = 0.0
    n_state = plant.qpos_index.size
    start = np.zeros(n_state) if system != "ur5" else np.array((0.0, -1.2, 1.4, -1.8, -1.57, 0.0))
    if system.startswith("flexarm"):
        rotors = plant.qpos_index[3:]
        inputs = range(3)
    else:
        rotors = plant.qpos_index
        inputs = range(len(plant.actuator_index))
    for i in inputs:
        for factor, moves in ((0.8, False), (1.5, True)):
            plant.reset(start, np.zeros(n_state))
            u = np.zeros(len(plant.actuator_index))
            u[i] = factor * friction.coulomb[i]
            plant.actuate(u)
            plant.step(500)
            moved = abs(plant.data.qpos[rotors[i]] - start[i if not system.startswith("flex") else 3 + i])
            if moves:
                assert moved > 0.01, (system, i, factor, moved)
            else:
                assert moved < 1e-3, (system, i, factor, moved)


def test_friction_leaves_the_controllers_model_and_the_nominal_plant_alone():
    arm = SYSTEMS.get("arm")
    rough = arm.plant(friction=FRICTION["arm"])
    plain = arm.plant()
    assert not np.any(plain.model.dof_frictionloss) and not np.any(plain.model.dof_damping)
    assert np.allclose(rough.model.dof_frictionloss, FRICTION["arm"].coulomb)
    assert not (rough.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)  # the stage runs
    assert DryFriction.of_limits((10.0,)).scaled(2.0).coulomb == (0.4,)


# -- actuators -----------------------------------------------------------------------------------

def _respond(model, commands, period=1e-3) -> np.ndarray:
    """What a stage delivers for a sequence of commands (one row each), one copy."""
    stage = model.stage(1, commands.shape[1], period)
    return np.array([stage(u[None], slice(None))[0] for u in commands])


@pytest.mark.parametrize("model", [MotorLag(0.0016, (50.0,)), T200Thrusters(tau=0.03)],
                         ids=["motor", "thruster"])
def test_a_lags_step_response_is_the_exponential_to_round_off(model):
    period, steps = 1e-3, 200
    m = 1
    if isinstance(model, T200Thrusters):
        target = float(curve(16.0)[t200.PWM.index(1700)])  # a thrust the table has
        tau = model.tau
    else:
        target, tau = 3.0, model.tau
    commands = np.zeros((steps + 1, m))
    commands[1:] = target
    out = _respond(model, commands, period)[:, 0]
    k = np.arange(steps + 1)
    exact = target * (1.0 - np.exp(-k * period / tau))
    assert out[0] == 0.0
    assert np.allclose(out, exact, rtol=1e-12, atol=1e-12 * target)


def test_the_t200_delivers_the_published_16v_points():
    """Every published 16 V command gives the table's thrust; asking for that thrust (outside
    the dead band) gives back that command; the band, the extremes and the asymmetry."""
    table = np.array(t200.thrust_kgf(16.0)) * t200.KGF
    pwm = np.array(t200.PWM, float)
    delivered = T200Thrusters().delivered(pwm)
    assert np.array_equal(delivered, table)
    outside = table != 0
    assert np.array_equal(nominal_command(table[outside]), pwm[outside])
    assert nominal_command(np.array([0.0]))[0] == 1500.0
    assert round(table.max(), 1) == 51.5 and round(table.min(), 1) == -39.9  # kgf 5.25 / 4.07
    band = pwm[table == 0]
    assert (band.min(), band.max()) == (1472.0, 1528.0)
    # a thrust below the smallest step lands on a band edge or on the first step: 0 or 0.04 kgf
    small = T200Thrusters().delivered(nominal_command(np.array([0.1, 0.3, -0.1])))
    assert set(np.round(small / t200.KGF, 2)) <= {0.0, 0.04, -0.04}
    assert np.all(np.diff(nominal_command(np.linspace(-39.9, 51.4, 400))) % 4 == 0)


def test_the_t200_at_another_supply_is_the_tables_curve_and_between_supplies_linear():
    assert np.array_equal(T200Thrusters(voltage=12.0).delivered(np.array([1900.0, 1100.0])),
                          np.array([3.71, -2.90]) * t200.KGF)
    mid = T200Thrusters(voltage=13.0).delivered(np.array([1900.0]))[0]
    assert mid == pytest.approx(0.5 * (3.71 + 4.52) * t200.KGF, rel=1e-12)
    with pytest.raises(Exception, match="21"):
        T200Thrusters(voltage=21.0)


def test_the_auv_allocates_its_forces_to_four_thrusters_and_sums_them_back():
    """Within the thrusters' range, the delivered generalized force is the commanded one to
    the map's resolution (4-us steps of at most 0.13 kgf per thruster)."""
    model = ACTUATORS["auv"]
    commands = np.tile([[20.0, -10.0, 0.5]], (400, 1))
    out = _respond(model, commands)
    assert np.allclose(out[-1], commands[-1], atol=4 * 0.13 * t200.KGF)
    assert not np.array_equal(out[-1], commands[-1])  # the map is not the identity


def test_the_pandas_torque_rate_never_exceeds_1000_nm_per_s_even_when_asked():
    """A law that flips between +-40 N m every other instant: libfranka's filter and limiter
    deliver a torque whose rate stays within 1000 N m/s, on the plant's ctrl."""
    case = prepare_case(SYSTEMS.get("panda"), 3, duration=0.2, scenarios=("actuators",))
    with case.plant as plant:
        episode = Episode(plant, case.reference, case.t, case.rate, 7, case.trajectory.initial_state(),
                          actuators=case.actuators, velocity_limits=case.velocity_limits)
        applied = []
        k = 0
        while not episode.over:
            episode.observe()
            gravity = np.zeros(7)
            u = gravity + (40.0 if k % 2 else -40.0) * np.array([1, 1, 1, 1, 0.1, 0.1, 0.1])
            if not episode.apply(u):
                break
            applied.append(plant.data.ctrl.copy())
            k += 1
    rate = np.abs(np.diff(np.array(applied), axis=0)) * case.rate
    assert rate.max() <= 1000.0 * (1 + 1e-12) and rate.max() > 900.0
    assert episode.status in ("ok", "stopped")


def test_a_velocity_limit_stops_the_run_with_its_status_and_the_joint_named():
    """The Panda's joint 7 driven at its full 12 N m passes 2.871 rad/s within a fraction of a
    second: the run ends 'stopped', the failure naming the joint and its limit."""
    from flatloops.runner.case import run_case

    class Spin:
        name = "spin"

        def step(self, t, x13, x46, ref):
            return np.array([0, 0, 0, 0, 0, 0, 12.0])

    result = run_case("panda", 3, duration=2.0, controller=lambda setup: Spin(), scenarios=("actuators",))
    run = result.run
    assert run.status == "stopped"
    assert "joint 7" in str(run.failure) and "2.871 rad/s" in str(run.failure)
    assert abs(run.x46[-1, 6]) > 2.871 and np.all(np.abs(run.x46[:-1, 6]) <= 2.871)
    assert run.t[-1] < 1.0


def test_the_controller_is_told_only_the_nominal_limits():
    for system in ("arm", "panda", "auv"):
        nominal = start_case(system, 3, 0.1).case
        real = start_case(system, 3, 0.1, scenarios=("actuators",)).case
        with nominal.plant, real.plant:
            assert np.array_equal(nominal.plant.input_limits(), real.plant.input_limits()), system


def test_libfrankas_filter_is_its_formula():
    """One step of the filter and limiter against libfranka's two lines, by hand."""
    model = FrankaTorqueInterface((87.0,), 100.0, 1000.0)
    out = _respond(model, np.array([[0.0], [0.5], [5.0]]))[:, 0]
    gain = 1e-3 / (1e-3 + 1 / (2 * math.pi * 100.0))
    first = gain * 0.5
    second = first + min(gain * 5.0 + (1 - gain) * first - first, 1.0)
    assert out[1] == pytest.approx(first, rel=1e-15) and out[2] == pytest.approx(second, rel=1e-15)
    assert out[2] - out[1] == pytest.approx(1.0, rel=1e-12)  # the rate limit bound


# -- batched = single ----------------------------------------------------------------------------

def _single(started):
    from flatloops.runner.sim import simulate

    c = started.case
    with c.plant:
        return simulate(c.plant, started.law, c.trajectory, c.duration, c.rate, noise=c.noise, delay=c.delay,
                        reference=c.reference, label=started.label, input_bias=c.input_bias,
                        actuators=c.actuators, velocity_limits=c.velocity_limits)


def _assert_batched_is_single(system, cases, duration=1.0):
    from flatloops.runner.batch_rows import simulate_started

    started = [start_case(system, tr, duration, controller=ctl, scenarios=tuple(sc.split("+")), seed=seed)
               for ctl, sc, tr, seed in cases]
    try:
        runs = simulate_started(started)
    finally:
        for s in started:
            s.case.plant.close()
    for case, run in zip(cases, runs, strict=True):
        ctl, sc, tr, seed = case
        single = _single(start_case(system, tr, duration, controller=ctl, scenarios=tuple(sc.split("+")),
                                    seed=seed))
        for name in ("t", "u", "e13", "e46", "lyapunov"):
            a, b = getattr(run, name), getattr(single, name)
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), (system, case, name)
        assert (run.status, str(run.failure)) == (single.status, str(single.failure)), (system, case)


SYSTEMS_NEW = ("arm", "auv", "ur5", "panda", "flexarm", "flexarm-stiff", "rov")


@pytest.mark.parametrize("system", [s if s in ("arm", "auv") else pytest.param(s, marks=pytest.mark.ci)
                                    for s in SYSTEMS_NEW])
@pytest.mark.parametrize("scenario", ["friction", "actuators", "real", "actuators+bias+slow"])
def test_batched_runs_are_bitwise_the_single_runs_under_the_real_loop(system, scenario):
    from flatloops.scenarios import applies

    if not applies(scenario, system):
        pytest.skip(f"{scenario} is not defined for {system}")
    seeds = (0, 1) if "real" in scenario else (0, 0)
    cases = [(ctl, scenario, tr, seed) for ctl in ("flatness", "flatness-dob") for tr, seed in ((3, seeds[0]),
                                                                                     (5, seeds[1]))]
    _assert_batched_is_single(system, cases, duration=2.0 if system in ("auv", "rov") else 1.0)


def test_copies_stopped_by_a_velocity_limit_end_alone_in_a_batch(monkeypatch):
    """Velocity limits low enough that some copies stop and others run on: each copy's run is
    its single run, statuses included."""
    from flatloops import scenarios

    monkeypatch.setitem(scenarios.ACTUATOR_VELOCITY_LIMITS, "ur5", (0.9,) * 6)
    monkeypatch.setitem(scenarios.SCENARIOS.get("actuators").per_system, "ur5",
                        scenarios.Conditions(velocity_limits=(0.9,) * 6))
    cases = [("flatness", "actuators", tr, 0) for tr in (1, 2, 3, 4, 5, 6)]
    _assert_batched_is_single("ur5", cases, duration=2.0)
    runs = [_single(start_case("ur5", tr, 2.0, scenarios=("actuators",))) for tr in (1, 2, 3, 4, 5, 6)]
    assert {r.status for r in runs} == {"ok", "stopped"}


@pytest.mark.parametrize("system", ["arm", "panda", "auv", "rov"])
def test_the_c_stages_are_bitwise_their_numpy_form(system):
    """Random commands (zeros and beyond the limits among them) on all copies, then on random
    subsets of them (copies that ended): outputs and states bitwise equal."""
    from flatloops.plants.actuators import numpy_reference

    model = ACTUATORS[system]
    m = {"arm": 3, "panda": 7, "auv": 3, "rov": 8}[system]
    scale = {"arm": 20, "panda": 60, "auv": 80, "rov": 45}[system]
    c_stage = model.stage(10, m, 1e-3)
    with numpy_reference():
        reference = model.stage(10, m, 1e-3)
    assert c_stage.c is not None and reference.c is None
    rng = np.random.default_rng(3)
    for k in range(300):
        rows = slice(None) if k < 100 else np.sort(rng.choice(10, size=rng.integers(1, 10), replace=False))
        u = rng.normal(size=(10 if k < 100 else len(rows), m)) * scale
        u[0, 0] = 0.0 if k % 7 == 0 else u[0, 0]
        assert np.array_equal(c_stage(u, rows), reference(u, rows)), k
        assert np.array_equal(c_stage.last, reference.last), k


def test_copies_with_and_without_the_friction_field_share_a_batch():
    """The Panda's real copies (their models carry the friction callback's numeric field) and its
    actuators copies (no field) in one batch, as a suite's task puts them: each its single run
    (the batch keeps a model per copy where the models differ in more than expandable fields)."""
    cases = [("flatness", "actuators", 3, 0), ("flatness", "real", 3, 0), ("flatness", "actuators", 5, 0),
             ("flatness", "real", 5, 1)]
    _assert_batched_is_single("panda", cases)


def test_the_real_loops_figures_are_drawn(tmp_path):
    """``python -m bench plot --real-loop``'s three figures, from the code the plant runs."""
    from bench.plot_real import figures

    paths = figures(tmp_path)
    assert [p.name for p in paths] == ["real-friction.png", "real-t200.png", "real-lag.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
