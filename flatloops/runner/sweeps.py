"""Sweeps: the suite's rows over a grid (or random samples) of gains and scenario magnitudes.

A *point* is a dict of values by name: the gains ``k1``, ``k2`` (and ``k3``, ``k4`` of longer
chains), one value for every axis, the magnitudes of :data:`MAGNITUDES`, each a physical
quantity with its unit (a payload mass, a current speed, a noise level as a multiple of the
``noise`` scenario's, a control rate, a delay), and the controller's own parameters
(``Controller.parameters``: any other name, e.g. ``bandwidth`` of ``flatness-dob``). A sweep
case is a suite case with scenario ``sweep`` and its ``point``; :func:`run_point` runs it
through :func:`flatloops.runner.case.run_case` (the point's magnitudes as
:class:`~flatloops.scenarios.Conditions`, its gains as the run's gains, its parameters and
those held fixed as the controller's ``params``), and its row is the suite's row plus ``point``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flatloops.controllers.loading import case_source
from flatloops.errors import InvalidParameter
from flatloops.estimators.loading import estimator_source
from flatloops.registry import Registry
from flatloops.scenarios import SCENARIOS, Conditions
from flatloops.systems import SYSTEMS

GAINS = ("k1", "k2", "k3", "k4")
VEHICLES = ("auv", "rov")  #: the systems in water (a current applies, a payload does not)


@dataclass(frozen=True)
class Magnitude:
    """A scenario magnitude a sweep can vary.

    Attributes:
        unit: its unit.
        description: one line.
        conditions: ``(system name, value) -> Conditions``; raises InvalidParameter where the
            magnitude does not apply to the system.
        whole: whether values must be whole numbers (a delay in samples).
    """

    unit: str
    description: str
    conditions: Callable[[str, float], Conditions] | None
    whole: bool = False
    #: for a magnitude of the sensors: ``(system name, value, sensors) -> sensors``, applied in
    #: turn to the sensing scenario's table (raises InvalidParameter where it does not apply)
    sensors: Callable[[str, float, tuple], tuple] | None = None


def _manipulator(name: str, system: str) -> int:
    if system in VEHICLES:
        raise InvalidParameter(f"magnitude {name!r} does not apply to the {system.upper()} (a manipulator's)")
    return SYSTEMS.get(system).n if not system.startswith("flexarm") else 3


def _scaled(scenario: str, system: str, value: float) -> Conditions:
    base = SCENARIOS.get(scenario).conditions(system)
    if scenario == "noise":
        if value == 0:
            return Conditions()
        scaled = tuple(tuple(value * s for s in half) for half in base.noise_std)
        return Conditions(noise_std=scaled, random=True)
    return Conditions(input_bias=tuple(value * b for b in base.input_bias))


def _current(system: str, value: float) -> Conditions:
    if system not in VEHICLES:
        raise InvalidParameter("magnitude 'current' applies to the AUV and the ROV only")
    return Conditions({"current": (value, 0.0) if system == "auv" else (value, 0.0, 0.0)})


#: the scenario magnitudes a sweep can vary, by name
MAGNITUDES: Registry[str, Magnitude] = Registry("sweep magnitude")
def _payload(system: str, value: float) -> Conditions:
    _manipulator("payload_mass", system)
    return Conditions({"payload_mass": value})


MAGNITUDES.register("payload_mass", Magnitude("kg", "a payload (30 mm sphere) at the tool", _payload))
MAGNITUDES.register("inertia_scale", Magnitude(
    "x", "every link's inertia (mass and rotational) scaled",
    lambda s, v: Conditions({"inertia_scale": (v,) * _manipulator("inertia_scale", s)})))
MAGNITUDES.register("current", Magnitude("m/s", "an ocean current along world x (AUV, ROV)", _current))
MAGNITUDES.register("noise", Magnitude("x", "measurement noise, times the noise scenario's",
                                       lambda s, v: _scaled("noise", s, v)))
MAGNITUDES.register("bias", Magnitude("x", "a constant input disturbance, times the bias scenario's",
                                      lambda s, v: _scaled("bias", s, v)))
MAGNITUDES.register("rate", Magnitude("Hz", "the control rate", lambda s, v: Conditions(rate=v)))
MAGNITUDES.register("delay", Magnitude("samples", "samples between computing and applying an input",
                                       lambda s, v: Conditions(delay=int(v)), whole=True))


def _friction(system: str, value: float) -> Conditions:
    from flatloops.scenarios import FRICTION

    if system not in FRICTION:
        raise InvalidParameter(f"magnitude 'friction' applies to the manipulators ({', '.join(FRICTION)}), "
                               f"not the {system.upper()}")
    return Conditions({"friction": FRICTION[system].scaled(value)})


def _thrusters(name: str, system: str, value: float) -> Conditions:
    from dataclasses import replace

    from flatloops.scenarios import ACTUATORS

    if system not in VEHICLES:
        raise InvalidParameter(f"magnitude {name!r} applies to the AUV and the ROV only (T200 thrusters)")
    model = replace(ACTUATORS[system], **{"voltage" if name == "voltage" else "tau": value})
    return Conditions(actuators=model)


def _sensor_noise(system: str, value: float, sensors: tuple) -> tuple:
    return tuple(s.scaled_noise(value) for s in sensors)


def _vehicle_sensor(name: str, sensor: str, field: str):
    """A magnitude setting ``field`` of the vehicles' sensor ``sensor``."""
    from dataclasses import replace

    def change(system: str, value: float, sensors: tuple) -> tuple:
        if system not in VEHICLES:
            raise InvalidParameter(f"magnitude {name!r} applies to the AUV and the ROV only (their {sensor})")
        return tuple(replace(s, **{field: value}) if s.name == sensor else s for s in sensors)

    return change


def _encoder_bits(system: str, value: float, sensors: tuple) -> tuple:
    from dataclasses import replace

    _manipulator("encoder_bits", system)
    return tuple(replace(s, resolution=2 * np.pi / 2 ** int(value)) if s.name == "encoders" else s
                 for s in sensors)


MAGNITUDES.register("friction", Magnitude(
    "x", "joint friction in the plant, times the friction scenario's (manipulators)", _friction))
MAGNITUDES.register("voltage", Magnitude(
    "V", "the T200 thrusters' supply, 10-20 (AUV, ROV; as the actuators scenario otherwise)",
    lambda s, v: _thrusters("voltage", s, v)))
MAGNITUDES.register("thruster_lag", Magnitude(
    "s", "the T200 thrust's time constant (AUV, ROV; as the actuators scenario otherwise)",
    lambda s, v: _thrusters("thruster_lag", s, v)))
MAGNITUDES.register("sensor_noise", Magnitude(
    "x", "every sensor's noise and bias (the fix's range and bearing errors), times the table's (sensing)",
    None, sensors=_sensor_noise))
MAGNITUDES.register("dvl_latency", Magnitude(
    "s", "the DVL's latency from validity to report (AUV, ROV; 0.19 in the table)", None,
    sensors=_vehicle_sensor("dvl_latency", "dvl", "latency")))
MAGNITUDES.register("dvl_rate", Magnitude(
    "Hz", "the DVL's rate (AUV, ROV; 5 in the table, 2-15 with altitude)", None,
    sensors=_vehicle_sensor("dvl_rate", "dvl", "rate")))
MAGNITUDES.register("fix_rate", Magnitude(
    "Hz", "the acoustic fix's rate (AUV, ROV; 1 in the table)", None,
    sensors=_vehicle_sensor("fix_rate", "fix", "rate")))
MAGNITUDES.register("encoder_bits", Magnitude(
    "bits", "the encoders' resolution, 2 pi / 2^bits rad (manipulators; 19 in the table)", None,
    sensors=_encoder_bits, whole=True))


def check_value(name: str, value: float) -> None:
    """Refuse a value no run could take (one line naming it and what is allowed); any name
    that is neither a gain nor a magnitude is a controller parameter, checked here for being
    finite and by its own check when the controller is built."""
    if name in GAINS:
        if not (math.isfinite(value) and value > 0):
            raise InvalidParameter(f"gain {name} = {value:g} is not allowed: gains must be > 0 [1/s]")
        return
    if name not in MAGNITUDES:
        if not math.isfinite(value):
            raise InvalidParameter(f"parameter {name} = {value:g} is not allowed: it must be finite")
        return
    magnitude = MAGNITUDES.get(name)
    positive = ("rate", "inertia_scale", "voltage", "thruster_lag")
    if not math.isfinite(value) or value < 0 or (name in positive and value == 0):
        raise InvalidParameter(f"{name} = {value:g} {magnitude.unit} is not allowed: it must be finite and "
                               + ("> 0" if name in positive else ">= 0"))
    if magnitude.whole and value != int(value):
        raise InvalidParameter(f"{name} = {value:g} is not allowed: a whole number of {magnitude.unit}")


def grid_points(grid: dict[str, list[float]]) -> list[dict]:
    """Every combination of the grid's values, in order (the first name varies slowest)."""
    for name, values in grid.items():
        for value in values:
            check_value(name, value)
    names = list(grid)
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*grid.values())]


def random_points(ranges: dict[str, tuple[float, float]], samples: int, seed: int) -> list[dict]:
    """``samples`` points drawn uniformly in the ranges (seeded; a whole magnitude rounded)."""
    rng = np.random.default_rng(seed)
    points = []
    for _ in range(samples):
        point = {}
        for name, (lo, hi) in ranges.items():
            value = float(rng.uniform(lo, hi))
            if name in MAGNITUDES and MAGNITUDES.get(name).whole:
                value = float(round(value))
            check_value(name, value)
            point[name] = value
        points.append(point)
    return points


def sweep_cases(systems, controllers, points, trajectories, seeds: int, params=None,
                estimator=None) -> list[dict]:
    """Every (system, controller, point, trajectory, seed); seeds where the point has noise (or
    the sensors' readings do). ``params``: controller parameters held fixed; each case gets (as
    ``params``) those its controller declares. ``estimator``: the points run under the ``sensing``
    scenario with this estimator (a name; systems it does not support are left out)."""
    from flatloops.controllers import resolve
    from flatloops.estimators import resolve_estimator
    from flatloops.scenarios import is_random

    est = None if estimator is None else resolve_estimator(estimator)
    cases = []
    for system in systems:
        if est is not None and not est.supports(system):
            continue
        for controller in controllers:
            spec = resolve(controller)
            if not spec.supports(system):
                continue
            own = spec.own_parameters(params or {})
            for point in points:
                noisy = point.get("noise", 0) > 0 or (est is not None and is_random("sensing", system))
                for trajectory in trajectories:
                    for seed in range(seeds if noisy else 1):
                        case = {"system": system, **spec.case_fields(), "scenario": "sweep",
                                "trajectory": trajectory, "seed": seed, "point": dict(point)}
                        if est is not None:
                            case.update(est.case_fields())
                        cases.append(dict(case, params=own) if own else case)
    return cases


def conditions_of(system: str, point: dict) -> Conditions:
    """The perturbations of ``point``'s magnitudes on ``system``, composed; the sensors'
    magnitudes each applied in turn to the sensing scenario's table."""
    from flatloops.scenarios import random_sensors

    out, sensors = Conditions(), None
    for name, value in point.items():
        if name not in MAGNITUDES:
            continue
        magnitude = MAGNITUDES.get(name)
        if magnitude.sensors is not None:
            base = sensors if sensors is not None else SCENARIOS.get("sensing").conditions(system).sensors
            sensors = magnitude.sensors(system, value, base)
        else:
            out = out.merge(magnitude.conditions(system, value))
    if sensors is not None:
        out = out.merge(Conditions(sensors=sensors, random=random_sensors(sensors)))
    return out


def parameters_of(case: dict) -> dict:
    """The controller parameters of a sweep case: those held fixed (``case["params"]``) and the
    point's names that are neither gains nor magnitudes (swept parameters)."""
    point = case["point"]
    swept = {name: value for name, value in point.items() if name not in GAINS and name not in MAGNITUDES}
    return {**case.get("params", {}), **swept}


def run_point(case: dict, duration: float | None = None, record_dir: str | Path | None = None) -> dict:
    """The row of one sweep case (the suite's row and ``point``); a case that cannot start (a
    magnitude that does not apply, a gain the controller refuses) is a row with status ``error``."""
    from flatloops.runner.case import run_case
    from flatloops.runner.rows import row_from

    return row_from(case, lambda: run_case(**point_arguments(case, duration)), record_dir)


def point_arguments(case: dict, duration: float | None = None) -> dict:
    """The keyword arguments of :func:`~flatloops.runner.case.run_case` for a sweep case (raises
    for a magnitude that does not apply to its system)."""
    point = case["point"]
    system = SYSTEMS.get(case["system"])
    more = [point.get(f"k{i}") for i in range(3, system.stages + 1)]
    return {"system": system, "trajectory": case["trajectory"], "duration": duration, "k1": point.get("k1"),
            "k2": point.get("k2"), "controller": case_source(case), "seed": case["seed"],
            "k_more": more if any(m is not None for m in more) else None,
            "conditions": point_conditions(case), "params": parameters_of(case) or None,
            "estimator": estimator_source(case)}


def point_conditions(case: dict) -> Conditions:
    """The :class:`~flatloops.scenarios.Conditions` of a sweep case (for planning batches): its
    magnitudes', under the sensing scenario when the case names an estimator."""
    conditions = conditions_of(case["system"], case["point"])
    if "estimator" in case:
        conditions = SCENARIOS.get("sensing").conditions(case["system"]).merge(conditions)
    return conditions


def run_points(cases: list[dict], duration: float | None = None,
               record_dir: str | Path | None = None) -> list[dict]:
    """The rows of sweep ``cases`` in batches, equal to :func:`run_point`'s but for ``wall_time``."""
    from flatloops.runner import batch_rows

    return batch_rows.run_rows(cases, duration, point_arguments, record_dir)
