"""The tracking-error thresholds CI enforces, from ``bench/thresholds.json``.

Each entry holds, per system and trajectory, the limit and the value measured when it was set
(default gains, 1 kHz, 10 s): limits are the measured value times the margin written in the
file's ``margins`` (settling time also has a lower limit), so that a regression (a sign error,
a dropped Coriolis term, a wrong derivative) falls outside them and a healthy run stays inside.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

from flatloops.errors import UnknownName
from flatloops.runner.metrics import Metrics

CHECKED = ("rms_e13", "max_e13", "settling_time")


@cache
def load_thresholds() -> dict:
    return json.loads(resources.files("bench").joinpath("thresholds.json").read_text())


#: The reduced matrix CI runs for the scenarios: per system, one trajectory and a duration [s]
#: (every controller x every scenario, seed 0).
CI_MATRIX = {"arm": (3, 10.0), "auv": (3, 20.0), "ur5": (3, 10.0), "panda": (3, 10.0),
             "flexarm": (3, 10.0), "flexarm-stiff": (3, 10.0), "rov": (2, 16.0)}


def ci_cases() -> list[dict]:
    """The cases of the CI matrix, as suite cases (with their duration): under ``sensing`` one
    per built-in estimator but truth (whose runs are the nominal ones), keyed
    ``controller/sensing/estimator`` in the file."""
    from flatloops.controllers import CONTROLLERS, resolve
    from flatloops.estimators import built_in_for
    from flatloops.scenarios import SCENARIOS

    out = []
    for system, (traj, duration) in CI_MATRIX.items():
        for scenario in SCENARIOS.keys():
            if not SCENARIOS.get(scenario).applies(system):
                continue
            sensing = SCENARIOS.get(scenario).conditions(system).sensors is not None
            estimators = [e for e in built_in_for(system) if e != "truth"] if sensing else [None]
            for controller in CONTROLLERS.keys():
                if not resolve(controller).supports(system):
                    continue
                for estimator in estimators:
                    case = {"system": system, "controller": controller, "scenario": scenario,
                            "trajectory": traj, "seed": 0, "duration": duration}
                    out.append(case if estimator is None else dict(case, estimator=estimator))
    return out


def ci_key(controller: str, scenario: str, estimator: str | None = None) -> str:
    """A CI-matrix case's key in the thresholds file: ``controller/scenario``, under sensing with
    ``/estimator``."""
    key = f"{controller}/{scenario}"
    return key if estimator in (None, "truth") else f"{key}/{estimator}"


def _entry(system: str, trajectory: int, controller: str, scenarios, duration: float | None,
           estimator: str | None = None) -> dict:
    """The thresholds file's entry for one case (see :func:`thresholds_for`); under sensing with
    truth, the case's runs are those without sensing, and so are its limits."""
    table = load_thresholds()
    if estimator in (None, "truth") and "sensing" in scenarios:
        scenarios = tuple(s for s in scenarios if s != "sensing") or ("nominal",)
    scenario = "+".join(scenarios)
    if (controller, scenario) == ("flatness", "nominal") and duration in (None, _default(system)):
        entry = table["systems"].get(system, {}).get(str(trajectory))
    else:
        ci = table["ci_matrix"].get(system, {})
        matches = ci.get("trajectory") == trajectory and duration in (None, ci.get("duration"))
        entry = ci.get("cases", {}).get(ci_key(controller, scenario, estimator)) if matches else None
    if entry is None:
        shown = f", estimator {estimator}" if estimator not in (None, "truth") else ""
        raise UnknownName(f"no CI thresholds for {system} trajectory {trajectory}, {controller}, "
                          f"{scenario}{shown}" + (f", {duration:g} s" if duration else ""))
    return entry


def thresholds_for(system: str, trajectory: int, controller: str = "flatness",
                   scenarios=("nominal",), duration: float | None = None,
                   estimator: str | None = None) -> dict[str, tuple[float, float]]:
    """Limits for one case: ``{metric: (lower, upper)}`` (lower is 0 where none is set).

    The nominal flatness case of every trajectory at the system's default duration has an
    entry; any controller and scenario has one on the CI matrix's trajectory and duration. A
    case measured to diverge (an entry with ``"status": "diverged"``) has no metric limits: it
    must go on diverging (see :func:`expected_status`). ``estimator``: under sensing, the
    estimator's name (truth: none; the CI matrix has each built-in one).
    """
    entry = _entry(system, trajectory, controller, scenarios, duration, estimator)
    return {name: (entry[name].get("lower", 0.0), entry[name]["limit"]) for name in CHECKED if name in entry}


def expected_status(system: str, trajectory: int, controller: str = "flatness", scenarios=("nominal",),
                    duration: float | None = None, estimator: str | None = None) -> str:
    """The status the case was measured with: ``ok``, or ``diverged`` for a case where that is
    the finding (the elastic arm at 100 Hz, say)."""
    return _entry(system, trajectory, controller, scenarios, duration, estimator).get("status", "ok")


def _default(system: str) -> float:
    from flatloops.systems import SYSTEMS

    return SYSTEMS.get(system).duration


def violations(metrics: Metrics, system: str, trajectory: int, controller: str = "flatness",
               scenarios=("nominal",), duration: float | None = None,
               estimator: str | None = None) -> list[str]:
    """One line per metric outside its limits, or a status other than the measured one (empty
    when the case passes). ``duration``: the run's requested length [s] (default: the time it
    reached, which is shorter for a run that failed)."""
    out = []
    duration = metrics.duration if duration is None else duration
    limits = thresholds_for(system, trajectory, controller, scenarios, duration, estimator)
    for name, (lower, upper) in limits.items():
        value = getattr(metrics, name)
        if value is None and name == "settling_time" and metrics.settled is False:
            out.append(f"{system} trajectory {trajectory}: settling_time has no value: the error never "
                       f"settled within the run ({metrics.duration:g} s)")
        elif value is None:
            out.append(f"{system} trajectory {trajectory}: {name} has no value (no steady part: the run "
                       f"reached {metrics.duration:g} s, the steady part starts at "
                       f"{metrics.steady_after:g} s)")
        elif not value <= upper:
            out.append(f"{system} trajectory {trajectory}: {name} = {value:.6g} exceeds {upper:.6g}")
        elif value < lower:
            out.append(f"{system} trajectory {trajectory}: {name} = {value:.6g} is below {lower:.6g} "
                       "(faster than the gains allow: the control law changed)")
    expected = expected_status(system, trajectory, controller, scenarios, duration, estimator)
    if metrics.status != expected:
        out.append(f"{system} trajectory {trajectory}: run {metrics.status}, measured {expected}")
    return out


# -- python -m bench check-thresholds ------------------------------------------------------------

def nominal_cases(systems) -> list[dict]:
    """The nominal flatness case of every trajectory of ``systems`` at each one's default
    duration, as suite cases with their ``duration``."""
    from flatloops.systems import SYSTEMS

    return [{"system": name, "controller": "flatness", "scenario": "nominal", "trajectory": int(traj),
             "seed": 0, "duration": _default(name)}
            for name in systems for traj in SYSTEMS.get(name).trajectories]


def threshold_cases(systems=None) -> list[dict]:
    """Every case with CI thresholds on ``systems`` (default: all): each trajectory's nominal
    flatness case, then the CI matrix (:func:`ci_cases`)."""
    from flatloops.systems import SYSTEMS

    systems = list(SYSTEMS.keys()) if systems is None else list(systems)
    return nominal_cases(systems) + [c for c in ci_cases() if c["system"] in systems]


def _task_rows(cases: list[dict]) -> list[dict]:
    """The rows of one task of alike cases, which share a duration (a pool's work)."""
    from flatloops.runner.evaluation import run_rows

    return run_rows([{k: v for k, v in c.items() if k != "duration"} for c in cases], cases[0]["duration"])


def threshold_rows(cases: list[dict], jobs: int = 1, timeout: float | None = None, on_row=None) -> list[dict]:
    """The rows of ``cases`` (each with its ``duration``) on the suite's batched path, on ``jobs``
    worker processes (:func:`flatloops.runner.pool.run_tasks`), in the order of ``cases``;
    ``on_row(case, row)`` as each comes."""
    from flatloops.runner.batch_rows import plan
    from flatloops.runner.evaluation import case_conditions
    from flatloops.runner.pool import run_tasks
    from flatloops.runner.rows import case_key

    tasks = []
    for duration in sorted({c["duration"] for c in cases}):
        mine = [c for c in cases if c["duration"] == duration]
        tasks += [(task, duration) for task in plan(mine, duration, case_conditions)]
    # the costliest first over all durations (an MPC copy solves a problem per step: ~50x another),
    # so that no long task starts last on one core while the other has finished
    tasks.sort(key=lambda t: -t[1] * sum(50 if c["controller"] == "mpc" else 1 for c in t[0]))
    rows: dict[str, dict] = {}

    def done(task: list[dict], task_rows: list[dict]) -> None:
        for case, row in zip(task, task_rows, strict=True):
            rows[case_key(case)] = row
            if on_row is not None:
                on_row(case, row)

    run_tasks([task for task, _ in tasks], _task_rows, (), jobs, done, timeout)
    return [rows[case_key(c)] for c in cases]


def row_violations(case: dict, row: dict) -> list[str]:
    """One line per way the row of ``case`` breaks its CI thresholds (empty when it passes): a
    run that could not start, timed out or crashed, a metric outside its limits, a status other
    than the one measured."""
    scenarios = tuple(case["scenario"].split("+"))
    shown = f" [{case['estimator']}]" if "estimator" in case else ""
    what = (f"{case['system']} trajectory {case['trajectory']}, {case['controller']}, "
            f"{case['scenario']}{shown}")
    if row["metrics"] is None:
        return [f"{what}: run {row['status']}: {row['failure']}"]
    metrics = dict(row["metrics"])
    if metrics.get("peak_u") is not None:
        metrics["peak_u"] = tuple(metrics["peak_u"])
    lines = violations(Metrics(**metrics), case["system"], case["trajectory"], case["controller"], scenarios,
                       case["duration"], case.get("estimator"))
    return [f"{line} ({case['controller']}, {case['scenario']}{shown})" for line in lines]


def main(args) -> int:
    """``python -m bench check-thresholds``: every case with CI thresholds on the systems given,
    a line per violation; exit 1 when any (what a user's CI runs)."""
    import sys
    import time

    from bench.exit_codes import EXIT_CHECK_FAILED

    cases = threshold_cases(args.systems)
    print(f"check-thresholds: {len(cases)} cases on {', '.join(args.systems)} "
          f"({args.jobs} processes)", file=sys.stderr, flush=True)
    begun = time.perf_counter()
    failed: list[str] = []

    def on_row(case: dict, row: dict) -> None:
        lines = row_violations(case, row)
        failed.extend(lines)
        for line in lines:
            print(f"check FAILED: {line}", file=sys.stderr, flush=True)

    threshold_rows(cases, args.jobs, args.timeout, on_row)
    took = time.perf_counter() - begun
    if failed:
        print(f"check-thresholds: {len(failed)} violations in {len(cases)} cases ({took:.0f} s)")
        return EXIT_CHECK_FAILED
    print(f"check-thresholds: all {len(cases)} cases within their CI thresholds ({took:.0f} s)")
    return 0
