"""The sensing scenario and the estimators: readings at their documented times, noise and
quantization within their statistics, the joint Kalman filter's gain against Kalata's closed form,
metrics of the truth, batches equal to single runs, and ``truth`` leaving the rows unchanged."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flatloops.errors import InvalidParameter
from flatloops.estimators import ColumnsEstimator, Estimator, resolve_estimator
from flatloops.estimators.axis_kalman import AxisKalman
from flatloops.parameters.sensors import ENCODER_RESOLUTION, SENSORS, SOUND_SPEED, Sensor
from flatloops.runner.case import run_case, start_case
from flatloops.sensing.stage import SensingStage

PERIOD = 1e-3


def _drive(stage: SensingStage, steps: int, x13, x46):
    """Every arrival of ``stage`` over ``steps`` instants of constant truth: (instant, name, arrivals)."""
    out = []
    for k in range(steps + 1):
        for name, a in stage.read(k, x13, x46).items():
            if a.arrived.any():
                out.append((k, name, a))
    return out


def test_every_sensor_reads_at_its_rate_and_arrives_after_its_latency():
    steps = 3000
    sensors = SENSORS["rov"]
    truth13 = np.array([[3.0, 4.0, 1.0, 0.1, -0.1, 0.5]])
    truth46 = np.array([[0.2, 0.1, 0.0, 0.0, 0.0, 0.05]])
    arrivals = _drive(SensingStage(sensors, steps, PERIOD, [7]), steps, truth13, truth46)
    for sensor in sensors:
        stride = round(1.0 / (sensor.rate * PERIOD))
        got = [(k, a) for k, name, a in arrivals if name == sensor.name]
        valid_times = [float(a.time[0]) for _, a in got]
        # a reading every stride instants, its time of validity exactly k T
        assert valid_times == [j * stride * PERIOD for j in range(len(got))]
        if sensor.name == "fix":  # late by the sound's travel time: 5 m horizontal, 10 m down
            latency = math.sqrt(25 + 100) / SOUND_SPEED
        else:
            latency = sensor.latency
        late = math.ceil(latency / PERIOD - 1e-9)
        assert [k for k, _ in got] == [round(t / PERIOD) + late for t in valid_times]
        expected = len(range(0, steps + 1 - late, stride))
        assert len(got) == expected, sensor.name
    assert math.ceil(0.19 / PERIOD - 1e-9) == 190  # the DVL's 0.19 s: 190 instants


def test_noise_bias_quantization_and_dropouts_have_their_statistics():
    steps = 200_000
    sensors = SENSORS["auv"]
    truth13, truth46 = np.array([[0.0, 0.0, 0.3]]), np.array([[0.1, -0.05, 0.02]])
    stage = SensingStage(sensors, steps, PERIOD, [3])
    readings = {s.name: [] for s in sensors}
    valid = {s.name: [] for s in sensors}
    for k in range(steps + 1):
        for name, a in stage.read(k, truth13, truth46).items():
            if a.arrived[0]:
                readings[name].append(a.value[0])
                valid[name].append(a.valid[0])
    imu = np.array(readings["imu"])
    n = len(imu)
    # heading: mean 0.3, std 1 deg, within 4 sigma of the estimates' own spread
    heading = sensors[0].noise[0]
    assert abs(imu[:, 0].mean() - 0.3) < 4 * heading / math.sqrt(n)
    assert abs(imu[:, 0].std() / heading - 1) < 4 / math.sqrt(2 * n)
    # the gyro: its white noise around the truth plus one constant bias, drawn once
    gyro = imu[:, 1] - 0.02
    assert abs(gyro.std() / sensors[0].noise[1] - 1) < 4 / math.sqrt(2 * n)
    assert abs(gyro.mean()) > 4 * sensors[0].noise[1] / math.sqrt(n)  # a bias is there (seed 3)
    # the DVL: 5 % dropouts (binomial bound), values quantized to 0.1 mm/s, NaN when invalid
    flags = np.array(valid["dvl"])
    p, m = sensors[1].dropout, len(flags)
    assert abs((~flags).mean() - p) < 4 * math.sqrt(p * (1 - p) / m)
    dvl = np.array(readings["dvl"])
    assert np.isnan(dvl[~flags]).all() and np.isfinite(dvl[flags]).all()
    steps_of = dvl[flags] / sensors[1].resolution
    assert np.allclose(steps_of, np.round(steps_of), atol=1e-6)
    # the fix: its radial and cross-range errors (at 0,0 the receiver is overhead: 0 across)
    fix = np.array(readings["fix"])
    assert abs(fix[:, 0].std() / (0.002 * 10.0) - 1) < 4 / math.sqrt(2 * len(fix))


def test_encoders_are_quantized_to_their_resolution_and_never_noisier():
    stage = SensingStage(SENSORS["panda"], 10, PERIOD, [0])
    q = np.linspace(-1, 1, 7)[None]
    a = stage.read(0, q, np.zeros((1, 7)))["encoders"]
    assert np.all(np.abs(a.value - q) <= ENCODER_RESOLUTION / 2 + 1e-15)
    assert np.allclose(a.value / ENCODER_RESOLUTION, np.round(a.value / ENCODER_RESOLUTION), atol=1e-6)


def test_the_joint_kalman_gain_converges_to_kalatas_steady_state_gains():
    """The discrete white-noise acceleration filter read every period: its steady-state gains are
    alpha and beta / T of Kalata's closed form (Bar-Shalom et al. 2001, eq. 6.5.3-20/21)."""
    t, sigma_a, sigma_w = 1e-3, 20.0, 1e-4
    kf = AxisKalman(np.zeros((1, 1)), np.zeros((1, 1)), 1.0, 1.0)
    for _ in range(20000):
        kf.predict(t, sigma_a**2)
        kf.update([0], np.ones(1, bool), np.zeros((1, 1)), sigma_w**2)
    lam = sigma_a * t * t / sigma_w
    root = math.sqrt(lam * lam + 8 * lam)
    alpha = -(lam * lam + 8 * lam - (lam + 4) * root) / 8
    beta = (lam * lam + 4 * lam - lam * root) / 4
    assert kf.gain[0][0, 0] == pytest.approx(alpha, rel=1e-9)
    assert kf.gain[1][0, 0] == pytest.approx(beta / t, rel=1e-9)


class _Offset(Estimator):
    """The encoders plus 0.01 rad on x13 (their difference for x46): an estimator with a constant
    error."""

    name = "offset-test"

    def __init__(self, setup):
        super().__init__(setup)
        self.x13, self.x46 = (np.array(v, float) for v in setup.initial_state)
        self.x13 = self.x13 + 0.01

    def estimate(self, t, readings, u):
        for reading in readings["encoders"]:
            if t > 0:
                self.x46 = (reading.value + 0.01 - self.x13) / self.setup.control_period
            self.x13 = reading.value + 0.01
        return self.x13, self.x46


def test_metrics_are_of_the_truth_not_of_the_estimate():
    """An estimator 0.01 rad off on every angle: flatness tracks the estimate, so the true error
    is about 0.01 rad (it would read ~0 on the estimate), and the estimation error says so."""
    result = run_case("arm", 1, duration=6.0, scenarios=("sensing",), estimator=_Offset)
    m = result.metrics
    assert result.run.status == "ok"
    assert m.rms_e13 == pytest.approx(0.01, rel=0.1)
    assert m.est_rms_e13 == pytest.approx(0.01, rel=0.05)
    assert result.estimator == "offset-test"


@pytest.mark.parametrize(("system", "estimator"), [("arm", "flat-kf"), ("auv", "ekf"), ("ur5", "joint-kf"),
                                                   ("flexarm", "filtered-difference"), ("auv", "flat-kf")])
def test_a_batch_of_estimated_runs_equals_its_single_runs_bitwise(system, estimator):
    from flatloops.runner.batch_rows import simulate_started

    cases = [(1, 0), (2, 1), (3, 2), (3, 5)]
    started = [start_case(system, tr, duration=2.0, scenarios=("sensing",), estimator=estimator, seed=sd)
               for tr, sd in cases]
    try:
        runs = simulate_started(started)
    finally:
        for s in started:
            s.case.plant.close()
    for (tr, sd), batched in zip(cases, runs, strict=True):
        single = run_case(system, tr, duration=2.0, scenarios=("sensing",), estimator=estimator, seed=sd).run
        for name in ("e13", "e46", "u", "est_e13", "est_e46"):
            assert np.array_equal(getattr(batched, name), getattr(single, name), equal_nan=True), name


def test_truth_leaves_the_rows_as_they_were():
    from flatloops.runner.evaluation import run_row

    case = {"system": "arm", "controller": "flatness", "scenario": "nominal", "trajectory": 3, "seed": 0}
    plain = run_row(case, duration=4.0)
    assert "estimator" not in plain and "est_rms_e13" not in plain["metrics"]
    sensed = run_row(dict(case, scenario="sensing", estimator="truth"), duration=4.0)
    assert sensed["metrics"]["est_rms_e13"] == 0.0
    same = {k: v for k, v in sensed["metrics"].items() if not k.startswith("est_")}
    assert same == plain["metrics"]


def test_an_estimator_without_sensing_or_on_another_system_is_refused():
    with pytest.raises(InvalidParameter, match="add the sensing scenario"):
        start_case("arm", 1, estimator="joint-kf")
    with pytest.raises(InvalidParameter, match="supports auv, rov, not 'arm'"):
        start_case("arm", 1, scenarios=("sensing",), estimator="ekf")
    with pytest.raises(InvalidParameter, match="unknown estimator 'nope'"):
        resolve_estimator("nope")


class _Raises(Estimator):
    name = "raises-test"

    def estimate(self, t, readings, u):
        if t > 0.5:
            raise RuntimeError("lost the encoders")
        return self.setup.initial_state


def test_an_estimator_that_raises_ends_its_run_with_the_reason():
    result = run_case("arm", 1, duration=2.0, scenarios=("sensing",), estimator=_Raises)
    assert result.run.status == "failed"
    assert "estimator 'raises-test' raised RuntimeError: lost the encoders" in str(result.run.failure)
    assert result.run.t[-1] == pytest.approx(0.5)


def test_the_sensor_tables_name_a_source_for_every_sensor():
    for system, sensors in SENSORS.items():
        for sensor in sensors:
            assert isinstance(sensor, Sensor) and sensor.source, (system, sensor.name)
            assert len(sensor.labels) == len(sensor.reads) == len(sensor.noise)


def test_evaluate_and_a_sweep_take_an_estimator():
    from flatloops.runner.evaluation import evaluate
    from flatloops.runner.sweeps import run_point, sweep_cases

    rows = evaluate("flatness", "auv", trajectories=[3], scenarios="nominal,sensing",
                    estimator=["truth", "ekf"], duration=16.0)
    shown = [(r["scenario"], r.get("estimator")) for r in rows]
    assert shown == [("nominal", None), ("sensing", "truth"), ("sensing", "ekf")]
    assert rows[2]["metrics"]["est_rms_e13"] > 0 and rows[1]["metrics"]["est_rms_e13"] == 0.0
    alone = run_case("auv", 3, duration=16.0, scenarios=("sensing",), estimator="ekf").metrics
    assert rows[2]["metrics"]["rms_e13"] == alone.rms_e13
    with pytest.raises(InvalidParameter, match="add the sensing scenario"):
        evaluate("flatness", "auv", trajectories=[3], estimator="ekf")
    cases = sweep_cases(["auv", "arm"], ["flatness"], [{"k1": 1.0}], [3], 1, estimator="ekf")  # its own k1
    assert [c["system"] for c in cases] == ["auv"]  # the arm has no ekf: left out
    row = run_point(cases[0], duration=16.0)
    assert row["estimator"] == "ekf" and row["metrics"]["rms_e13"] == alone.rms_e13


def test_environments_observe_the_estimate_or_the_readings_as_the_benchmark_runs():
    from flatloops.controllers import resolve
    from flatloops.envs.tracking import TrackingEnv
    from flatloops.trajectories.base import Reference

    env = TrackingEnv("auv", 3, "sensing", seed=1, estimator="ekf", duration=16.0)
    law = resolve("flatness").build(env.controller_setup())
    obs, info = env.reset()
    done = False
    while not done:
        ref = Reference(obs[6:9], obs[9:12], obs[12:15])
        out = law.step(info["t"], obs[:3], obs[3:6], ref)
        obs, _, terminated, truncated, info = env.step(getattr(out, "u", out))
        done = terminated or truncated
    alone = run_case("auv", 3, duration=16.0, scenarios=("sensing",), estimator="ekf", seed=1).metrics
    assert info["metrics"]["rms_e13"] == alone.rms_e13
    assert info["metrics"]["est_rms_e13"] == alone.est_rms_e13
    env.close()
    # the readings themselves: the DVL's first (0.19 s late) is fresh at instant 190, not before
    env = TrackingEnv("auv", 3, observation="sensors", duration=1.0, seed=2)
    assert env.scenarios == ("nominal", "sensing")
    obs, _ = env.reset()
    dvl = slice(2 + 3, 2 + 3 + 2 + 3)  # imu: 2 values + 3 flags, then the dvl's
    assert obs[dvl][2] == 0 and obs[dvl][:2].tolist() == [0.0, 0.0]
    for k in range(1, 191):
        obs, *_ = env.step(np.zeros(3))
        assert obs[dvl][2] == (1.0 if k == 190 else 0.0), k
    assert obs[dvl][4] == pytest.approx(0.19)  # its age: validity at t = 0
    env.close()
    with pytest.raises(InvalidParameter, match="observation 'pixels' is not allowed"):
        TrackingEnv("arm", 3, observation="pixels")
    with pytest.raises(InvalidParameter, match="the agent observes the readings themselves"):
        TrackingEnv("arm", 3, observation="sensors", estimator="joint-kf")


@pytest.mark.parametrize("kind", [{"scenario": "sensing", "estimator": "ekf"},
                                  {"scenario": "nominal", "observation": "sensors"}])
def test_the_vector_environment_equals_its_single_environments_under_sensing(kind):
    from flatloops.envs.tracking import TrackingEnv
    from flatloops.envs.vector import TrackingVectorEnv

    options = {k: v for k, v in kind.items() if k != "scenario"}
    trajs = [1, 2, 3, 3]
    vec = TrackingVectorEnv(4, "auv", trajectory=trajs, scenario=kind["scenario"], seed=5, duration=2.0,
                            **options)
    singles = [TrackingEnv("auv", tr, kind["scenario"], 5 + i, 2.0, **options) for i, tr in enumerate(trajs)]
    obs, _ = vec.reset()
    assert np.array_equal(obs, np.stack([env.reset()[0] for env in singles]))
    rng = np.random.default_rng(0)
    for _ in range(300):
        actions = rng.normal(size=(4, 3)) * 5
        obs, rewards, *_ = vec.step(actions)
        outs = [env.step(actions[i]) for i, env in enumerate(singles)]
        assert np.array_equal(obs, np.stack([o[0] for o in outs]))
        assert np.array_equal(rewards, [o[1] for o in outs])
    vec.close()
    for env in singles:
        env.close()


def test_the_recording_holds_truth_readings_and_estimate(tmp_path):
    from test_cli import read_series

    from flatloops.runner.case import record_case

    result = run_case("auv", 3, duration=3.0, scenarios=("sensing",), estimator="ekf", seed=4)
    path = record_case(result, tmp_path / "auv.rrd")
    series = read_series(path)
    run = result.run
    both = series["/auv/sensing/x1"].reshape(len(run.t), 2)
    assert np.array_equal(both[:, 0], run.x13[:, 0])
    assert np.array_equal(both[:, 1], run.x13[:, 0] + run.est_e13[:, 0])
    dvl = run.readings["dvl"]
    valid = dvl[:, 2] > 0
    assert np.array_equal(series["/auv/sensing/readings/dvl/1"][:, 0], dvl[valid, 3])
    assert np.allclose(series["/auv/sensing/readings/dvl/1@t"], dvl[valid, 1], atol=1e-9)
    assert np.allclose(dvl[:, 0] - dvl[:, 1], 0.19, atol=1e-9)  # arrival - validity: the latency


class _Unsteady(Estimator):
    name = "unsteady-test"

    def estimate(self, t, readings, u):
        x13, x46 = self.setup.initial_state
        return x13 + np.random.default_rng().normal(size=x13.shape) * 1e-9, x46


class _Short(Estimator):
    name = "short-test"

    def estimate(self, t, readings, u):
        x13, x46 = self.setup.initial_state
        return x13[:-1], x46


class _Crowd(ColumnsEstimator):
    """A columns estimator that is not elementwise: it mixes the copies."""

    name = "crowd-test"
    columns = True

    def start(self, x13, x46):
        self.x13, self.x46 = x13.copy(), x46.copy()

    def rows(self, t, arrivals, u):
        a = arrivals["encoders"]
        if a.arrived.any():
            self.x13 = np.where(a.arrived[:, None], a.value, self.x13)
        return self.x13 + 1e-6 * self.x13.mean(axis=0), self.x46.copy(), None


@pytest.mark.parametrize(("estimator", "problem"), [
    ("truth", None), ("joint-kf", None), (_Unsteady, "not deterministic"),
    (_Short, "returned x13 of shape (2,)"), (_Crowd, "the batched estimates and single runs differ")])
def test_check_estimator_finds_what_is_wrong(estimator, problem):
    from flatloops.testing import check_estimator

    report = check_estimator(estimator, ["arm"], duration=0.3)
    if problem is None:
        assert report.ok, report
    else:
        assert not report.ok and problem in str(report), report


def test_tuning_cases_run_their_sensing_scenarios_with_the_estimator():
    from flatloops.controllers import resolve
    from flatloops.runner.tuning import tuning_arguments, tuning_cases

    cases = tuning_cases("arm", resolve("flatness"), [{"k1": 4.0}], ["nominal", "sensing"], [3], 1, None,
                         "flat-kf")
    assert [c.get("estimator") for c in cases] == [None, "flat-kf"]
    arguments = tuning_arguments(cases[1], 4.0)
    assert arguments["estimator"] == "flat-kf" and arguments["scenarios"] == ("sensing",)
    tuned = run_case(**arguments).metrics
    alone = run_case("arm", 3, duration=4.0, k1=4.0, scenarios=("sensing",), estimator="flat-kf").metrics
    assert tuned.est_rms_e46 == alone.est_rms_e46 > 0 and tuned.rms_e13 == alone.rms_e13 > 0


def test_sweep_magnitudes_of_the_sensors_compose_on_the_table():
    from flatloops.runner.sweeps import conditions_of

    point = {"dvl_latency": 0.5, "fix_rate": 2.0, "k1": 1.0}
    sensors = {s.name: s for s in conditions_of("auv", point).sensors}
    assert sensors["dvl"].latency == 0.5 and sensors["fix"].rate == 2.0 and sensors["dvl"].rate == 5.0
    quiet = conditions_of("rov", {"sensor_noise": 0.0})
    assert all(not any(s.noise) and not any(s.bias or ()) for s in quiet.sensors)
    assert quiet.random  # the DVL's dropouts are still drawn
    assert not conditions_of("panda", {"sensor_noise": 3.0}).random  # encoders: quantization alone
    coarse = conditions_of("panda", {"encoder_bits": 12}).sensors[0]
    assert coarse.resolution == 2 * math.pi / 2**12
    with pytest.raises(InvalidParameter, match="'dvl_latency' applies to the AUV and the ROV only"):
        conditions_of("arm", {"dvl_latency": 0.1})
    # a coarser encoder costs the filtered difference: its velocity error grows with the step
    fine = run_case("arm", 3, duration=4.0, scenarios=("sensing",), estimator="filtered-difference")
    rough = run_case("arm", 3, duration=4.0, estimator="filtered-difference",
                     conditions=conditions_of("arm", {"encoder_bits": 12}))
    assert rough.metrics.est_rms_e13 > 50 * fine.metrics.est_rms_e13


def test_sweep_and_tuning_cases_name_an_outside_estimator_by_what_resolves_it():
    """An estimator given as module:attribute, labelled by its own name: the case carries both, and
    what a worker runs is resolved from the source (as the suite's cases do)."""
    from flatloops.controllers import resolve
    from flatloops.runner.sweeps import point_arguments, sweep_cases
    from flatloops.runner.tuning import tuning_arguments, tuning_cases

    (case,) = sweep_cases(["arm"], ["flatness"], [{"k1": 5.0}], [3], 1, estimator="test_sensing:_Offset")
    assert (case["estimator"], case["estimator_source"]) == ("offset-test", "test_sensing:_Offset")
    assert point_arguments(case)["estimator"] == "test_sensing:_Offset"
    (tuned,) = tuning_cases("arm", resolve("flatness"), [{"k1": 5.0}], ["sensing"], [3], 1, None,
                            "test_sensing:_Offset")
    assert tuned["estimator"] == "offset-test"
    assert tuning_arguments(tuned)["estimator"] == "test_sensing:_Offset"


def test_each_sensor_says_its_own_error_latency_and_randomness():
    """The sensors' own methods, against their definitions: a fix's latency bound is its range's
    travel time (300 m / 1500 m/s), its randomness and scaled noise include its range and bearing
    errors, and a plain sensor's reading covariance is its noise's plus its quantization's."""
    from dataclasses import replace

    import numpy as np

    from flatloops.parameters.sensors import SENSORS, AcousticFix

    fix = next(s for s in SENSORS["auv"] if isinstance(s, AcousticFix))
    assert fix.longest_latency == fix.latency + 0.2 and fix.draws == 2
    quiet = replace(fix, range_error=0.0, bearing_error=0.0)
    assert fix.random and not quiet.random and replace(quiet, bearing_error=0.01).random
    doubled = fix.scaled_noise(2.0)
    assert (doubled.range_error, doubled.bearing_error) == (2 * fix.range_error, 2 * fix.bearing_error)
    states = np.array([[3.0, 4.0, 0.0, 0.0, 0.0, 0.0]])
    at = fix.covariance(np.array([3.0]), np.array([4.0]))
    np.testing.assert_array_equal(fix.reading_covariance(states), at)
    encoders = SENSORS["arm"][0]
    assert not encoders.random and encoders.longest_latency == 0 and encoders.draws == 3
    expected = np.diag(np.asarray(encoders.noise) ** 2 + encoders.resolution**2 / 12)
    np.testing.assert_array_equal(encoders.reading_covariance(np.zeros((2, 6)))[1], expected)


def test_every_vehicle_trajectory_stays_within_the_range_the_filters_remember():
    """The filters remember an acoustic fix's travel time up to its max_range (300 m: 0.2 s of
    sound); every AUV and ROV reference keeps its slant range from the receiver below it."""
    import numpy as np

    from flatloops.parameters.sensors import AcousticFix
    from flatloops.runner.case import start_case

    for system in ("auv", "rov"):
        fix = next(s for s in SENSORS[system] if isinstance(s, AcousticFix))
        for traj in range(1, 9):
            case = start_case(system, traj).case
            with case.plant:
                p = np.asarray(case.reference.p)
            slant, _, _, _ = fix.geometry(p[:, fix.reads[0]], p[:, fix.reads[1]])
            assert slant.max() < fix.max_range, (system, traj, slant.max())
