"""``python -m bench``: run one case, list what there is, measure performance.

Exit codes: 0 success; 1 ``--check`` found a metric above its CI threshold; 2 bad input (one
line on stderr, no traceback); 3 the run itself failed (divergence), with when and why;
130 interrupted by Ctrl-C (the recording up to then is kept, the JSON is whole).
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
import uuid
from pathlib import Path

from bench import options
from bench.exit_codes import EXIT_BAD_INPUT, EXIT_CHECK_FAILED, EXIT_INTERRUPTED, EXIT_RUN_FAILED
from flatloops.controllers import CONTROLLERS, resolve
from flatloops.controllers.loading import entry_point_controllers
from flatloops.errors import FlatloopsError, InvalidParameter
from flatloops.registry import Registry
from flatloops.runner.case import DEFAULT_RATE
from flatloops.runner.metrics import SETTLING_BAND
from flatloops.runner.sim import control_times
from flatloops.runner.sweeps import MAGNITUDES
from flatloops.scenarios import SCENARIOS, compose, is_random
from flatloops.systems import SYSTEMS, System
from flatloops.util import debug
from flatloops.util.compute_time import step_times
from flatloops.util.compute_time import summary as compute_summary
from flatloops.util.interrupts import deferred_interrupt
from flatloops.util.io import file_stem

SUITE_SYSTEMS = ("arm", "auv")  #: the suite's default systems (the leaderboard of docs/leaderboards.md)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # noqa: D102
        raise InvalidParameter(message)












def _add_timeout(p: argparse.ArgumentParser) -> None:
    """A suite's, sweep's or tune's ``--timeout``."""
    from bench.executors import DEFAULT_TIMEOUT

    p.add_argument("--timeout", type=options.positive("--timeout", "[s]"), default=DEFAULT_TIMEOUT,
                   metavar="S",
                   help=f"wall seconds per run (default: {DEFAULT_TIMEOUT:g}): a run past it gets the "
                        "status timeout; one that kills its process the status crashed; the others go on")


def _add_run_options(p: argparse.ArgumentParser, system: System) -> None:
    n = system.n
    trajs = system.trajectories.keys()
    p.add_argument("--traj", metavar="N", default=None,
                   help=f"trajectory number, {trajs[0]}-{trajs[-1]} (see --list); required unless --list")
    p.add_argument("--list", action="store_true", help="list the trajectories with their purpose and exit")
    p.add_argument("--duration", type=options.positive("the duration", "[s]"), default=system.duration,
                   metavar="S", help=f"simulated time [s] (default: {system.duration:g})")
    p.add_argument("--rate", type=options.positive("the control rate", "[Hz]"), default=None, metavar="HZ",
                   help=f"control rate [Hz], zero-order hold between samples (default: {DEFAULT_RATE:g}); "
                        "physics steps at the largest dt <= --physics-dt that divides the period (RK4); "
                        "not with a scenario that sets the rate (slow)")
    p.add_argument("--physics-dt", type=options.positive("the physics step", "[s]"), default=None,
                   metavar="S",
                   help=f"the largest physics step [s], to check convergence (default: "
                        f"{system.physics_dt:g}; "
                        "chosen so that halving it moves the nominal error by < 1 %%; python -m bench "
                        "convergence)")
    gains_metavar = ",".join(["K"] * n)
    p.add_argument("--k1", type=options.gain_list, metavar=gains_metavar,
                   help=f"stage-1 gains K1 [1/s], {n} comma-separated values or one for all "
                        f"(default: {','.join(f'{k:g}' for k in system.k1)})")
    p.add_argument("--k2", type=options.gain_list, metavar=gains_metavar,
                   help=f"stage-2 gains K2 [1/s], {n} values or one "
                        f"(default: {','.join(f'{k:g}' for k in system.k2)})")
    for stage in range(3, system.stages + 1):
        default = system.more_gains[stage - 3]
        p.add_argument(f"--k{stage}", type=options.gain_list, metavar=gains_metavar,
                       help=f"stage-{stage} gains K{stage} [1/s], {n} values or one "
                            f"(default: {','.join(f'{k:g}' for k in default)})")
    p.add_argument("--out", metavar="PATH", type=options.path("--out"),
                   help=f"Rerun recording to write (default: runs/{system.name}-traj<N>.rrd)")
    p.add_argument("--json", metavar="PATH", type=options.path("--json"),
                   help="metrics as JSON (default: the recording's path with .json)")
    p.add_argument("--no-record", action="store_true", help="write no Rerun recording")
    p.add_argument("--video", metavar="PATH.mp4", type=options.path("--video"),
                   help="also draw the run with MuJoCo's renderer into an MP4 (needs the video extra: "
                        "pip install \"flatloops[video]\"; without it, a folder of PNG frames at PATH "
                        "without .mp4)")
    p.add_argument("--fps", type=options.positive("--fps", "[1/s]"), default=30.0, metavar="N",
                   help="frames per second of --video (1-240; default: 30)")
    p.add_argument("--check", action="store_true",
                   help="exit 1 when a metric exceeds its CI threshold in bench/thresholds.json")
    p.add_argument("--controller", default="flatness", type=options.controller_name, metavar="NAME",
                   help=f"controller: {', '.join(CONTROLLERS.keys())} (default: flatness; their gains "
                        "are matched to the flatness poles -k1, -k2), an installed entry-point name, or "
                        "module:attribute of your own (see docs/own-controller.md)")
    p.add_argument("--scenario", default=("nominal",), type=options.scenario_names, metavar="A+B",
                   help="the scenario, several composed with + (e.g. mismatch+noise): "
                        f"{', '.join(SCENARIOS.keys())} (default: nominal)")
    p.add_argument("--seed", type=options.whole("--seed", 0), default=0, metavar="N",
                   help="seed of the random scenarios (noise), a whole number >= 0 (default: 0)")
    p.add_argument("--no-match", action="store_true",
                   help="give backstepping K1, K2 as they are instead of matching its poles")
    p.add_argument("--debug", action="store_true",
                   help="print the full traceback of a controller's error (as FLATLOOPS_DEBUG=1 does)")
    p.add_argument("--timeout", type=options.positive("--timeout", "[s]"), default=None, metavar="S",
                   help="wall seconds the run may take (default: no limit): past it the run ends with "
                        "the status timeout, keeping what ran until then, even if the controller never "
                        "returns from its step")
    p.add_argument("--param", type=options.parameter_list, default={}, metavar="NAME=V,...",
                   help="the controller's own parameters, e.g. boundary_layer=0.1 for smc, k0 for "
                        "flatness-i, bandwidth for flatness-dob, adaptation_gain for adaptive "
                        "(python -m bench --list shows each controller's)")
    p.add_argument("--estimator", default=None, type=options.estimator_name, metavar="NAME",
                   help="under --scenario sensing, what turns the readings into the state the controller "
                        "receives: truth (default), filtered-difference, joint-kf, flat-kf, ekf, an "
                        "entry-point name or module:attribute (docs/sensing.md)")
    p.add_argument("--estimator-param", type=options.parameter_list, default={}, metavar="NAME=V,...",
                   help="the estimator's own parameters, e.g. cutoff=50 for filtered-difference")


def _check_estimator(args: argparse.Namespace, system: System) -> None:
    """Refuse, before the run, an estimator the system or the scenario cannot take."""
    from flatloops.estimators import resolve_estimator

    spec = resolve_estimator(args.estimator)
    spec.check_system(system.name)
    if compose(args.scenario, system.name).sensors is None and (not spec.truth or args.estimator_param):
        given = [name for name in args.scenario if name != "nominal"]
        raise InvalidParameter(f"--estimator {spec.label} needs the sensors' readings: add the sensing "
                               f"scenario (--scenario {'+'.join(('sensing', *given))}); without it the "
                               "controller reads the state")


def _trajectory_number(system: System, text: str | None) -> int:
    trajs = system.trajectories.keys()
    allowed = f"{system.name} has trajectories {trajs[0]}-{trajs[-1]}"
    if text is None:
        raise InvalidParameter(f"--traj is required; {allowed}")
    try:
        number = int(text)
    except ValueError:
        raise InvalidParameter(f"--traj {text!r} is not a whole number; {allowed}") from None
    if number not in system.trajectories:
        raise InvalidParameter(f"--traj {number} does not exist; {allowed}")
    return number


def _gains_for(system: System, option: str, values: list[float] | None) -> list[float] | None:
    if values is not None and len(values) not in (1, system.n):
        raise InvalidParameter(
            f"{option} has {len(values)} entries; {system.name} needs {system.n} (one per axis) or 1")
    return values


def case_name(system: str, number: int, controller: str, scenarios: tuple[str, ...], seed: int,
              settings: dict | None = None) -> str:
    """File stem of a case: ``arm-traj3`` for the defaults, else with controller, scenarios,
    seed, and every setting that differs from its default (``settings``: ``duration`` [s],
    ``rate`` [Hz], ``physics_dt`` [s], ``k1``, ``k2``, ``match``; None where default), so that runs with other
    settings never overwrite each other's files: ``arm-traj3-d2s-500hz-k1_3_3_3``."""
    name = f"{system}-traj{number}"
    if (controller, tuple(scenarios)) != ("flatness", ("nominal",)):
        name += f"-{file_stem(controller)}-{'+'.join(scenarios)}"
        if is_random("+".join(scenarios), system):
            name += f"-seed{seed}"
    settings = settings or {}
    if settings.get("duration") is not None:
        name += f"-d{settings['duration']:g}s"
    if settings.get("physics_dt") is not None:
        name += f"-dt{settings['physics_dt'] * 1e3:g}ms"
    if settings.get("rate") is not None:
        name += f"-{settings['rate']:g}hz"
    for gain in sorted(k for k in settings if k.startswith("k") and k[1:].isdigit()):
        if settings.get(gain) is not None:
            name += f"-{gain}_" + "_".join(f"{k:g}" for k in settings[gain])
    if settings.get("match") is False:
        name += "-nomatch"
    for key, value in sorted((settings.get("params") or {}).items()):
        name += f"-{file_stem(key)}" + (file_stem(value) if isinstance(value, str) else f"{value:g}")
    if settings.get("estimator") not in (None, "truth"):
        name += f"-est-{file_stem(settings['estimator'])}"
    for key, value in sorted((settings.get("estimator_params") or {}).items()):
        name += f"-{file_stem(key)}" + (file_stem(value) if isinstance(value, str) else f"{value:g}")
    return name


def _list_trajectories(system: System) -> int:
    print(f"{system.name}: {system.description}")
    for number, cls in system.trajectories.items():
        print(f"  {number}  {cls.purpose}")
    return 0


def _fmt(value: float) -> str:
    return "n/a" if value is None else f"{value:.6g}"


def metrics_rows(result) -> list[tuple[str, str]]:
    """The metrics table as (label, value) rows; values are the JSON's numbers to 6 digits."""
    m, sys_ = result.metrics, result.system
    after = f"t >= {m.steady_after:g} s"
    steady = m.rms_e13 is not None

    def _steady(value):
        return _fmt(value) if steady else "no steady part"

    unit13, unit46 = sys_.e13_unit, sys_.e46_unit
    rows = [
        (f"rms_e13 ({after}) {unit13}", _steady(m.rms_e13)),
        (f"max_e13 ({after}) {unit13}", _steady(m.max_e13)),
        (f"rms_e46 ({after}) {unit46}", _steady(m.rms_e46)),
        (f"max_e46 ({after}) {unit46}", _steady(m.max_e46)),
        (f"settling_time ({SETTLING_BAND:.0%} band) [s]",
         "never settled" if m.settled is False else _fmt(m.settling_time)),
    ]
    peaks = m.peak_u if m.peak_u is not None else [None] * len(sys_.u_labels)
    rows += [(f"peak_u{i + 1} |{lab.split()[0]}| {' '.join(lab.split()[1:])}", _fmt(v))
             for i, (lab, v) in enumerate(zip(sys_.u_labels, peaks, strict=True))]
    rows += [
        (f"effort (integral of |u|^2 dt) {sys_.effort_unit}", _fmt(m.effort)),
        ("final_V", _fmt(m.final_V)),
        ("V_floor (max V, steady part)", _steady(m.V_floor)),
        ("V_monotone (until the floor)", "n/a" if m.V_monotone is None else "yes" if m.V_monotone else "no"),
        ("V_max_rise (relative to V(0))", _fmt(m.V_max_rise)),
    ]
    if m.estimated:
        part = f"(t >= {m.steady_after:g} s)"
        rows += [(f"est_rms_e13 {part} (estimate - truth)", _steady(m.est_rms_e13)),
                 (f"est_rms_e46 {part} (estimate - truth)", _steady(m.est_rms_e46))]
    return rows


def _summary(result, rows: list[tuple[str, str]]) -> str:
    s = result.settings()
    head = (f"# {result.system.name}, trajectory {result.trajectory.number}\n\n"
            f"{result.trajectory.purpose}\n\n"
            f"status: {result.run.status}; control {s['rate']:g} Hz (zero-order hold); physics "
            f"{s['integrator']} dt {s['physics_dt'] * 1e3:g} ms; K1 = {s['k1']}; K2 = {s['k2']}\n\n"
            "| metric | value |\n|---|---|\n")
    return head + "".join(f"| {k} | {v} |\n" for k, v in rows)


def _run(args: argparse.Namespace, system: System) -> int:
    from flatloops.runner.case import record_case, run_case
    from flatloops.util.io import ensure_writable, write_json
    from flatloops.util.provenance import provenance

    number = _trajectory_number(system, args.traj)
    k1 = _gains_for(system, "--k1", args.k1)
    k2 = _gains_for(system, "--k2", args.k2)
    k_more = [_gains_for(system, f"--k{i}", getattr(args, f"k{i}")) for i in range(3, system.stages + 1)]
    scenario_rate = compose(args.scenario, system.name).rate
    if args.rate is not None and scenario_rate is not None:
        raise InvalidParameter(f"--rate {args.rate:g} conflicts with the scenario "
                               f"{'+'.join(args.scenario)!r}, which controls at {scenario_rate:g} Hz; "
                               "drop one of them")
    if args.no_record and args.out is not None:
        raise InvalidParameter("--out names the recording, and --no-record writes none; drop one of them")
    duration = system.duration if args.duration is None else args.duration
    rate = args.rate or DEFAULT_RATE
    changed = {"duration": None if duration == system.duration else duration, "rate": args.rate,
               "physics_dt": args.physics_dt,
               "k1": k1, "k2": k2, "match": not args.no_match, "params": args.param,
               **{f"k{i + 3}": k for i, k in enumerate(k_more)},
               "estimator": args.estimator, "estimator_params": args.estimator_param}
    spec = resolve(args.controller)
    label = spec.label  # the one label of this controller (rows, files, thresholds)
    stem = case_name(system.name, number, label, args.scenario, args.seed, changed)
    out = args.out or Path("runs") / f"{stem}.rrd"
    json_path = args.json or out.with_suffix(".json")
    if not args.no_record and json_path.resolve() == out.resolve():
        raise InvalidParameter(f"--json {str(json_path)!r} is the recording's path too; give them different "
                               "names")
    if args.check:  # fail before the run when this case has no thresholds
        from bench.thresholds import thresholds_for

        thresholds_for(system.name, number, label, args.scenario, duration, args.estimator)
    rate_used = scenario_rate or rate
    spec.check_system(system.name)
    _check_estimator(args, system)
    if args.param:  # refuse a parameter the controller does not take, or a bad value, now
        from flatloops.controllers import Setup
        from flatloops.method.gains import Gains

        gains = Gains.of(k1 or system.k1, k2 or system.k2, system.n,
                         *[k or d for k, d in zip(k_more, system.more_gains, strict=True)])
        spec.build(Setup.of(system, gains=gains, rate=rate_used, params=args.param))
    if not args.no_record:
        ensure_writable(out, "--out")
    ensure_writable(json_path, "--json")
    if args.video is not None:
        from flatloops.runner.render import check_fps

        ensure_writable(args.video, "--video")
        check_fps(args.fps)
    control_times(duration, rate_used, system.n)  # refuse a run beyond the memory budget now
    print(f"{system.name} trajectory {number}: simulating {duration:g} s at {rate_used:g} Hz ...",
          file=sys.stderr, flush=True)
    started = time.perf_counter()
    result = run_case(system, number, duration, rate, k1, k2, spec, args.scenario,
                      args.seed, match=not args.no_match, k_more=k_more, params=args.param,
                      physics_dt=args.physics_dt, timeout=args.timeout, watched=True,
                      estimator=args.estimator, estimator_params=args.estimator_param)
    wall = time.perf_counter() - started
    rows = metrics_rows(result)
    s = result.settings()
    print(f"{system.name} trajectory {number}: {result.trajectory.purpose}")
    if (label, args.scenario) != ("flatness", ("nominal",)):
        estimated = f", estimator {result.estimator}" if result.estimator is not None else ""
        print(f"controller {label}, scenario {'+'.join(args.scenario)}, seed {args.seed}{estimated}")
    gains = "".join(f"K{i} = {','.join(f'{k:g}' for k in s[f'k{i}'])}, "
                    for i in range(1, 10) if f"k{i}" in s)
    print(f"control {s['rate']:g} Hz (ZOH), physics {s['integrator']} dt {s['physics_dt'] * 1e3:g} ms "
          f"x{s['substeps']}, {gains}status {result.run.status}")
    wall_label, step_label = "wall time [s] (real-time factor)", "controller step [us] (median/p99/max)"
    width = max(len(k) for k in [wall_label, step_label, *(k for k, _ in rows)])
    for k, v in rows:
        print(f"  {k:<{width}}  {v}")
    print(f"  {wall_label:<{width}}  {wall:.3f} ({result.metrics.duration / wall:.1f}x)")
    compute = compute_summary(result.run.compute, result.run.period)
    if compute is not None and compute["wall_median"] is not None:
        print(f"  {step_label:<{width}}  {step_times(compute)}")
    run_id = str(uuid.uuid4())
    with deferred_interrupt():  # the recording and its JSON are replaced together, or neither
        if not args.no_record:
            record_case(result, out, _summary(result, rows), recording_id=run_id)
        write_json(json_path, {
            "run_id": run_id,
            "system": system.name,
            "trajectory": number,
            "purpose": result.trajectory.purpose,
            "status": result.run.status,
            "failure": str(result.run.failure) if result.run.failure else None,
            "settings": s,
            "metrics": result.metrics.as_dict(),
            "recording": None if args.no_record else str(out),
            "wall_time": wall,
            "compute": compute_summary(result.run.compute, result.run.period),
            "provenance": provenance(),
        })
    if args.video is not None:
        from flatloops.runner.render import write_video

        print(f"video: {write_video(result.plant, result.run, args.video, fps=args.fps)}")
    if not args.no_record:
        print(f"recording: {out}  (open with: rerun {out})")
    print(f"metrics: {json_path}")
    if result.run.status == "interrupted":
        print(f"bench: interrupted at t = {result.metrics.duration:.3f} s; kept what ran until then",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if result.run.failure is not None:
        print(f"bench: run failed: {result.run.failure}", file=sys.stderr)
        return EXIT_RUN_FAILED
    if args.check:
        from bench.thresholds import violations

        failed = violations(result.metrics, system.name, number, label, args.scenario, duration,
                            args.estimator)
        for line in failed:
            print(f"check FAILED: {line}", file=sys.stderr)
        if failed:
            return EXIT_CHECK_FAILED
        print("check: all metrics within their CI thresholds")
    return 0


def _system_command(system: System):
    def command(args: argparse.Namespace) -> int:
        if args.list:
            return _list_trajectories(system)
        return _run(args, system)

    return command


def _perf_command(args: argparse.Namespace) -> int:
    from bench.perf import main as perf_main

    return perf_main(args, _systems_of)


def _systems_of(command_name: str, extra: list[str]) -> list[str]:
    """The systems ``python -m bench COMMAND EXTRA`` runs (none if its options are bad: the run
    itself then says why)."""
    try:
        return list(_build_parser()[0].parse_args([command_name, *extra]).systems)
    except (FlatloopsError, SystemExit):
        return []


def _convergence_command(args: argparse.Namespace) -> int:
    from bench.convergence import main as convergence_main

    return convergence_main(args)


def _plot_command(args: argparse.Namespace) -> int:
    from bench.plot import main as plot_main

    return plot_main(args)


def _suite_command(args: argparse.Namespace) -> int:
    from bench.suite import run_suite

    return run_suite(args)


def _sweep_command(args: argparse.Namespace) -> int:
    from bench.sweep import run_sweep

    return run_sweep(args)








def _check_thresholds_command(args: argparse.Namespace) -> int:
    from bench.thresholds import main as check_main

    return check_main(args)


def _tune_command(args: argparse.Namespace) -> int:
    from bench.tune import run_tune

    return run_tune(args)


def _learn_command(args: argparse.Namespace) -> int:
    from bench.learn import run_learn

    return run_learn(args)


def _claims_command(args: argparse.Namespace) -> int:
    from bench.claims import main as claims_main

    return claims_main(args)


def _figures_command(args: argparse.Namespace) -> int:
    from bench.figures import main as figures_main

    return figures_main(args)


def _export_fmu_command(args: argparse.Namespace) -> int:
    from bench.export_fmu import main as export_main

    return export_main(args)


def _compare_command(args: argparse.Namespace) -> int:
    from bench.compare import main as compare_main

    return compare_main(args)


def _conformance_command(function: str, args: argparse.Namespace) -> int:
    """``check-controller`` and ``check-estimator``: ``flatloops.testing``'s ``function``."""
    import flatloops.testing

    report = getattr(flatloops.testing, function)(args.spec, args.systems)
    print(report)
    return 0 if report.ok else EXIT_CHECK_FAILED


def _list_factories(registry, entry_points: dict, width: int, option: str, systems: bool, own: str) -> None:
    """``--list``'s lines of the built-ins of ``registry`` (with their parameters, set by
    ``option``, and, if ``systems``, the systems they support), the installed ones, and yours."""
    for name, entry in registry.items():
        supported = f" ({', '.join(entry.systems)})" if systems and getattr(entry, "systems", None) else ""
        print(f"  {name:<{width}} {entry.description}{supported}")
        for key, param in getattr(entry, "parameters", {}).items():
            unit = f" [{param.unit}]" if param.unit else ""
            print(f"  {'':<{width}}   {option} {key}=...{unit}: {param.description}")
    for name, target in entry_points.items():
        if name not in registry:
            print(f"  {name:<{width}} installed: {target.value}")
    print(f"  {'module:attr':<{width}} {own}")


def _table_command(args: argparse.Namespace) -> int:
    from bench.table import main as table_main

    return table_main(args)




def _build_parser() -> tuple[_Parser, Registry]:
    parser = _Parser(
        prog="python -m bench",
        description="Flatness-based control in successive loops, with MuJoCo in the loop.",
        epilog="Example: python -m bench arm --traj 3   (then: rerun runs/arm-traj3.rrd)",
    )
    parser.add_argument("--list", dest="list_systems", action="store_true",
                        help="list the systems and commands and exit")
    parser.add_argument("--debug", action="store_true",
                        help="anywhere on the line: print the full traceback of a controller's error "
                             "(as FLATLOOPS_DEBUG=1 does; the suite's workers too)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands: Registry = Registry("system or command")
    for name, system in SYSTEMS.items():
        p = sub.add_parser(name, help=system.description, description=system.description)
        _add_run_options(p, system)
        commands.register(name, _system_command(system))
    suite = sub.add_parser("suite", help="run the controllers x scenarios x trajectories matrix",
                           description="Run the matrix in parallel processes, one JSONL row per "
                                       "finished run, then write a Markdown leaderboard.")
    suite.add_argument("--systems", type=options.system_list, default=list(SUITE_SYSTEMS), metavar="A,B",
                       help=f"comma-separated systems, any of {', '.join(SYSTEMS.keys())} (default: "
                            f"{','.join(SUITE_SYSTEMS)}, the paper's two case studies)")
    suite.add_argument("--controllers", type=options.controller_list, default=None, metavar="A,B",
                       help=f"comma-separated controllers (default: every built-in one, "
                            f"{','.join(CONTROLLERS.keys())}, on the systems it supports)")
    suite.add_argument("--scenarios", type=options.scenario_list, default=SCENARIOS.keys(), metavar="A,B+C",
                       help="comma-separated scenarios, '+' composes (e.g. nominal,mismatch+noise; "
                            f"default: {','.join(SCENARIOS.keys())})")
    suite.add_argument("--estimators", type=options.estimator_list, default=None, metavar="A,B",
                       help="for the scenarios with sensing, a matrix axis of estimators (default: every "
                            "built-in one each system supports; docs/sensing.md)")
    suite.add_argument("--trajs", type=options.trajectory_range, default=list(range(1, 9)), metavar="RANGE",
                       help="trajectories, e.g. 1-8, 3 or 1,3,5-6 (default: 1-8)")
    suite.add_argument("--seeds", type=options.whole("--seeds", 1), default=3, metavar="N",
                       help="seeds per random scenario (noise) (default: 3)")
    suite.add_argument("--param", type=options.parameter_list, default={}, metavar="NAME=V,...",
                       help="controller parameters, each given to the controllers that declare it "
                            "(e.g. boundary_layer=0.1 for smc; python -m bench --list shows them)")
    suite.add_argument("--jobs", type=options.whole("--jobs", 1), default=os.cpu_count() or 1, metavar="N",
                       help=f"parallel processes (default: {os.cpu_count() or 1}, the cores)")
    suite.add_argument("--duration", type=options.positive("the duration", "[s]"), default=None, metavar="S",
                       help="simulated time per run [s] (default: each system's)")
    suite.add_argument("--out", type=options.path("--out"), default=Path("runs") / "suite", metavar="DIR",
                       help="folder for results.jsonl, leaderboard.md, recordings (default: runs/suite)")
    suite.add_argument("--resume", action="store_true", help="skip the runs already in results.jsonl")
    suite.add_argument("--record", action="store_true", help="also write a Rerun recording per run")
    _add_timeout(suite)
    suite.add_argument("--executor", default="local", choices=("local", "ray"),
                       help="where the runs execute: local processes (default) or Ray (a local "
                            "cluster of --jobs CPUs, or --ray-address)")
    suite.add_argument("--ray-address", default=None, metavar="ADDRESS",
                       help="the Ray cluster to connect to (default: $RAY_ADDRESS, else a local one)")
    suite.add_argument("--batch-size", type=options.whole("--batch-size", 1), default=None, metavar="N",
                       help="at most N runs stepped together in one batch (default: as many as 64 "
                            "or the memory bound of 400 MB per batch allow)")
    suite.add_argument("--no-batch", dest="batch", action="store_false",
                       help="run each case alone instead of stepping alike cases together in one "
                            "MuJoCo batch (the rows are the same but for wall_time)")
    commands.register("suite", _suite_command)
    sweep = sub.add_parser("sweep",
                           help="rows over a grid or random samples of gains, scenario magnitudes and "
                                "controller parameters",
                           description="Run controllers over a grid (--grid) or random samples (--random "
                                       "with --range) of gains (k1, k2, k3, k4) and scenario magnitudes "
                                       f"({', '.join(MAGNITUDES.keys())}) and the controllers' own "
                                       "parameters; rows like the suite's, resumable; "
                                       "then OUT/sweep.md (robustness tables, k1 x k2 heat maps) and, with "
                                       "matplotlib, OUT/sweep.png.")
    sweep.add_argument("--systems", type=options.system_list, default=["arm"], metavar="A,B",
                       help="comma-separated systems (default: arm)")
    sweep.add_argument("--controllers", type=options.controller_list, default=["flatness"], metavar="A,B",
                       help="comma-separated controllers (default: flatness)")
    sweep.add_argument("--grid", action="append", default=[], metavar="NAME=V1,V2,...",
                       help="a swept name and its values; repeat for a grid (e.g. --grid "
                            "payload_mass=0,0.1,0.2 --grid k1=2,5,10)")
    sweep.add_argument("--random", type=options.whole("--random", 1), default=None, metavar="N",
                       help="N random points instead of a grid, uniform in the --range's")
    sweep.add_argument("--range", action="append", default=[], metavar="NAME=LOW:HIGH",
                       help="a swept name's interval for --random; repeat for more")
    sweep.add_argument("--sample-seed", type=options.whole("--sample-seed", 0), default=0, metavar="S",
                       help="seed of the random points (default: 0)")
    sweep.add_argument("--trajs", type=options.trajectory_range, default=[3], metavar="RANGE",
                       help="trajectories, e.g. 1-8 or 1,3 (default: 3)")
    sweep.add_argument("--estimator", default=None, type=options.estimator_name, metavar="NAME",
                       help="run every point under the sensing scenario with this estimator (systems it does "
                            "not support are left out; docs/sensing.md)")
    sweep.add_argument("--seeds", type=options.whole("--seeds", 1), default=1, metavar="N",
                       help="seeds at points with noise (default: 1)")
    sweep.add_argument("--param", type=options.parameter_list, default={}, metavar="NAME=V,...",
                       help="controller parameters held fixed, each given to the controllers that "
                            "declare it (a parameter can be swept too: --grid bandwidth=10,20,40)")
    sweep.add_argument("--jobs", type=options.whole("--jobs", 1), default=os.cpu_count() or 1, metavar="N",
                       help="parallel processes (default: the number of CPUs)")
    sweep.add_argument("--duration", type=options.positive("the duration", "[s]"), default=None, metavar="S",
                       help="simulated time per run [s] (default: each system's)")
    sweep.add_argument("--out", type=options.path("--out"), default=Path("runs") / "sweep", metavar="DIR",
                       help="output folder (default: runs/sweep)")
    sweep.add_argument("--resume", action="store_true", help="skip the runs already in results.jsonl")
    _add_timeout(sweep)
    sweep.add_argument("--executor", default="local", choices=("local", "ray"),
                       help="local processes (default) or Ray")
    sweep.add_argument("--ray-address", default=None, metavar="ADDRESS",
                       help="the Ray cluster to connect to (default: $RAY_ADDRESS, else a local one)")
    sweep.add_argument("--parquet", action="store_true",
                       help="also write OUT/results.parquet (one row per run, a column per metric and "
                            "swept name; needs pandas and pyarrow: the [analysis] extra)")
    sweep.add_argument("--batch-size", type=options.whole("--batch-size", 1), default=None, metavar="N",
                       help="at most N runs stepped together in one batch (default: as many as 64 "
                            "or the memory bound of 400 MB per batch allow)")
    sweep.add_argument("--no-batch", dest="batch", action="store_false",
                       help="run each case alone instead of in MuJoCo batches (same rows but wall_time)")
    commands.register("sweep", _sweep_command)
    tune = sub.add_parser("tune", help="search a controller's gains and parameters with CMA-ES",
                          description="Search a controller's gains (k1, k2, ...: one value for every axis) "
                                      "and numeric parameters with CMA-ES (the cma library: pip install "
                                      "\"flatloops[tune]\") on batched runs, minimising the median (or "
                                      "CVaR) of rms_e13 over the tuning cases, a failed run counting as "
                                      "1000; resumable; then the start and the best point on held-out "
                                      "trajectories and seeds, and OUT/tune.json, tune.md, tune.png.")
    tune.add_argument("--system", required=True, type=options.system_name, metavar="NAME",
                      help=f"the system ({', '.join(SYSTEMS.keys())})")
    tune.add_argument("--controller", default="flatness", type=options.controller_name, metavar="NAME",
                      help="the controller (default: flatness), as elsewhere")
    tune.add_argument("--params", required=True, metavar="A,B",
                      help="the tuned names: gains k1, k2, ... and the controller's numeric parameters")
    tune.add_argument("--range", action="append", default=[], metavar="NAME=LOW:HIGH",
                      help="a tuned name's bounds, 0 < LOW < HIGH (default: its start / 10 to x 10)")
    tune.add_argument("--start", type=options.parameter_list, default={}, metavar="NAME=V,...",
                      help="the starting point (default: the system's gains, the parameters' defaults)")
    tune.add_argument("--estimator", default=None, type=options.estimator_name, metavar="NAME",
                      help="the estimator of the scenarios with sensing (default: truth; docs/sensing.md)")
    tune.add_argument("--scenarios", type=options.scenario_list, default=["nominal"], metavar="A,B+C",
                      help="scenarios of the tuning cases (default: nominal)")
    tune.add_argument("--trajs", type=options.trajectory_range, default=[1, 2, 3, 4], metavar="RANGE",
                      help="trajectories of the tuning cases (default: 1-4)")
    tune.add_argument("--holdout-trajs", type=options.trajectory_range, default=None, metavar="RANGE",
                      help="trajectories the best point is checked on (default: every other one)")
    tune.add_argument("--seeds", type=options.whole("--seeds", 1), default=1, metavar="N",
                      help="seeds per random scenario; the held-out cases take the next N (default: 1)")
    tune.add_argument("--objective", default="median", choices=("median", "cvar"),
                      help="median, or cvar (the mean of the worst --alpha fraction) of rms_e13")
    tune.add_argument("--alpha", type=options.fraction("--alpha"), default=0.5, metavar="A",
                      help="the CVaR's fraction, in (0, 1] (default: 0.5)")
    tune.add_argument("--effort-weight", type=options.non_negative("--effort-weight", ""), default=0.0,
                      metavar="W", help="adds W x the median effort (integral of |u|^2) to the objective")
    tune.add_argument("--generations", type=options.whole("--generations", 1), default=8, metavar="G",
                      help="CMA-ES generations after the start (default: 8)")
    tune.add_argument("--popsize", type=options.whole("--popsize", 2), default=None, metavar="P",
                      help="points per generation (default: CMA-ES's, 4 + 3 ln(dimension))")
    tune.add_argument("--sigma", type=options.fraction("--sigma"), default=0.3, metavar="S",
                      help="CMA-ES's initial step in the unit cube of the log bounds (default: 0.3)")
    tune.add_argument("--search-seed", type=options.whole("--search-seed", 0), default=0, metavar="S",
                      help="CMA-ES's seed (default: 0)")
    tune.add_argument("--param", type=options.parameter_list, default={}, metavar="NAME=V,...",
                      help="controller parameters held fixed")
    tune.add_argument("--duration", type=options.positive("the duration", "[s]"), default=None, metavar="S",
                      help="simulated time per run [s] (default: the system's)")
    tune.add_argument("--out", type=options.path("--out"), default=Path("runs") / "tune", metavar="DIR",
                      help="folder for results.jsonl, holdout/, tune.json, tune.md, tune.png "
                           "(default: runs/tune)")
    tune.add_argument("--resume", action="store_true", help="replay the search from the rows and go on")
    tune.add_argument("--jobs", type=options.whole("--jobs", 1), default=os.cpu_count() or 1, metavar="N",
                      help=f"parallel processes (default: {os.cpu_count() or 1})")
    _add_timeout(tune)
    tune.add_argument("--executor", default="local", choices=("local", "ray"), help="as the suite's")
    tune.add_argument("--ray-address", default=None, metavar="ADDRESS", help="as the suite's")
    tune.add_argument("--batch-size", type=options.whole("--batch-size", 1), default=None, metavar="N",
                      help="at most N runs in one batch")
    tune.add_argument("--no-batch", dest="batch", action="store_false", help="run each case alone")
    commands.register("tune", _tune_command)
    learn = sub.add_parser("learn", help="train the learned controller's residual policy (PPO, sbx-rl)",
                           description="Train the residual policy of the controller 'learned' with PPO "
                                       "from sbx-rl (pip install \"flatloops[learn]\") on the training "
                                       "cases of the system, write the policy file, and run the held-out "
                                       "case (trajectory 3 under mismatch) with flatness and with it.")
    learn.add_argument("--system", required=True, choices=("arm", "auv"), help="the system")
    learn.add_argument("--steps", type=options.whole("--steps", 1), default=None, metavar="N",
                       help="decisions to train for (default: the system's, bench/learn.py)")
    learn.add_argument("--seed", type=options.whole("--seed", 0), default=0, metavar="S",
                       help="the seed of PPO and of the environments (default 0)")
    learn.add_argument("--out", type=options.path("--out"), required=True, metavar="PATH.npz",
                       help="the policy file to write (the committed ones: assets/policies/SYSTEM.npz)")
    commands.register("learn", _learn_command)
    plot = sub.add_parser("plot", help="PNG of controllers' tracking errors, or of a suite's rows "
                                       "(needs matplotlib)",
                          description="Error curves of controllers on one trajectory per system, "
                                      "nominal and perturbed, or with --results the median rms e13 of "
                                      "a suite's rows (pip install 'flatloops[plot]').")
    plot.add_argument("--out", type=options.path("--out"),
                      default=Path("results") / "figures" / "controllers.png",
                      metavar="PATH",
                      help="PNG to write (default: results/figures/controllers.png)")
    plot.add_argument("--controllers", type=options.controller_list, default=None, metavar="A,B",
                      help="controllers to run and draw, built-in, installed or module:attribute "
                           "(default: flatness,backstepping,ctc,pd)")
    plot.add_argument("--duration", type=options.positive("the duration", "[s]"), default=None, metavar="S",
                      help="simulated time per curve [s] (default: each system's)")
    plot.add_argument("--results", type=options.path("--results"), default=None, metavar="DIR",
                      help="draw the rows of a suite or sweep already run (its --out folder) instead: "
                           "median rms e13 per controller and scenario, one panel per system")
    plot.add_argument("--real-loop", action="store_true",
                      help="draw the real loop's models instead (docs/real-loop.md): real-friction.png, "
                           "real-t200.png and real-lag.png in the folder of --out")
    plot.add_argument("--profiles", action="store_true",
                      help="draw the performance profiles of a suite's rows instead (--results DIR, default "
                           "results/suite): per system, the fraction of cases each controller does within "
                           "tau x flatness's error, against tau")
    plot.add_argument("--sensing", action="store_true",
                      help="draw what the controller measures instead (docs/sensing.md): sensing-auv.png, "
                           "sensing-rov.png and sensing-panda.png in the folder of --out")
    commands.register("plot", _plot_command)
    perf = sub.add_parser("perf", help="measure the cost of each part of a control step",
                          description="Cost per control step of mj_step, Pinocchio, the controller, "
                                      "recording and the whole loop, measured in one process.")
    perf.add_argument("--duration", type=options.positive("the duration", "[s]"), default=2.0,
                      metavar="S", help="simulated time of the timed runs [s] (default: 2; 10 for steadier "
                                        "figures)")
    perf.add_argument("--repeat", type=options.whole("--repeat", 1), default=3, metavar="N",
                      help="repetitions; the fastest counts (default: 3)")
    perf.add_argument("--systems", type=options.system_list, default=["arm", "auv"], metavar="A,B",
                      help=f"comma-separated systems (default: arm,auv, the case studies; all: "
                           f"{','.join(SYSTEMS.keys())})")
    perf.add_argument("--envs", action="store_true",
                      help="also measure the Gymnasium vector environment's steps per second (64 copies "
                           "of the first system's) against SyncVectorEnv and Reacher-v5")
    perf.add_argument("--ways", action="store_true",
                      help="also measure each way a controller comes in (in process, FMU, ZeroMQ ipc and "
                           "tcp, the exported flatness FMU) for the same law: its step and the ratio")
    perf.add_argument("--suite", action="store_true",
                      help="also run the default suite (batched) and print its wall time, steps per "
                           "second and peak memory")
    perf.add_argument("--suite-args", default=None, metavar="ARGS",
                      help='the suite\'s options instead of the default matrix, e.g. '
                           '"--controllers flatness,ctc --trajs 1-2"')
    perf.add_argument("--sweep", default=None, metavar="ARGS",
                      help='also run a sweep with these options (batched) against its physics floor, e.g. '
                           '"--systems arm --random 10000 --range payload_mass=0:0.5 --duration 1"')
    perf.add_argument("--jobs", type=options.whole("--jobs", 1), default=os.cpu_count() or 1, metavar="N",
                      help="processes of the --suite and --sweep runs (default: the cores)")
    commands.register("perf", _perf_command)
    table = sub.add_parser("table", help="Markdown table of the nominal metrics of every trajectory",
                           description="Run every trajectory at the defaults and print the metrics "
                                       "as a Markdown table (the documentation's tables).")
    table.add_argument("--systems", type=options.system_list, default=SYSTEMS.keys(), metavar="A,B",
                       help=f"comma-separated systems (default: {','.join(SYSTEMS.keys())})")
    commands.register("table", _table_command)
    convergence = sub.add_parser(
        "convergence", help="each system's nominal error at its physics step, half and a quarter of it",
        description="Run flatness's nominal case of every trajectory at each system's physics step h, "
                    "h/2 and h/4 and print the Markdown table of rms_e13 and its changes (the "
                    "documentation's Physics step table). --check: exit 1 where halving h moves rms_e13 by "
                    "1 % or more.")
    convergence.add_argument("--systems", type=options.system_list, default=SYSTEMS.keys(), metavar="A,B",
                             help=f"comma-separated systems (default: {','.join(SYSTEMS.keys())})")
    convergence.add_argument("--trajs", type=options.trajectory_range, default=None, metavar="1-8",
                             help="trajectories (default: all)")
    convergence.add_argument("--jobs", type=options.whole("--jobs", 1), default=os.cpu_count() or 1,
                             metavar="N", help="processes (default: the cores)")
    convergence.add_argument("--check", action="store_true",
                             help="exit 1 when a system's default step is not converged")
    commands.register("convergence", _convergence_command)
    compare = sub.add_parser("compare", help="a paired comparison of two controllers over the same cases",
                             description="Compare controller A with B case by case (the same systems, "
                                         "scenarios, trajectories and seeds): the median of A's rms e13 "
                                         "over B's with its 95 %% interval, the probability that A beats B "
                                         "with its interval, a Wilcoxon signed-rank p-value (SciPy), and "
                                         "which is better where the evidence says so.")
    compare.add_argument("a", type=options.controller_name, metavar="A", help="a controller")
    compare.add_argument("b", type=options.controller_name, metavar="B", help="the other")
    compare.add_argument("--systems", type=options.system_list, default=["arm"], metavar="A,B",
                         help="systems (default: arm)")
    compare.add_argument("--scenarios", type=options.scenario_list, default=["nominal"], metavar="A,B+C",
                         help="scenarios, ',' lists, '+' composes (default: nominal)")
    compare.add_argument("--results", default=None, type=options.path("--results"), metavar="DIR",
                         help="compare the rows of a suite already run (its --out folder) instead of running")
    compare.add_argument("--trajs", type=options.trajectory_range, default=list(range(1, 9)), metavar="RANGE",
                         help="trajectories when running (default: 1-8)")
    compare.add_argument("--seeds", type=options.whole("--seeds", 1), default=3, metavar="N",
                         help="seeds per random scenario when running (default: 3)")
    compare.add_argument("--duration", type=options.positive("the duration", "[s]"), default=None,
                         metavar="S", help="simulated time per run [s] when running (default: each system's)")
    compare.add_argument("--jobs", type=options.whole("--jobs", 1), default=os.cpu_count() or 1, metavar="N",
                         help="processes when running (default: the cores)")
    commands.register("compare", _compare_command)
    sub.add_parser("claims", help="the paper's claims measured one by one: writes docs/claims.md",
                            description="Run the experiments that test each claim of the paper (global "
                                        "asymptotic stability, decoupled rates, V' < 0, every state's "
                                        "tracking, backstepping's substitution, the gain condition) and "
                                        "write docs/claims.md with their figures and verdicts (about 3 "
                                        "minutes).")
    commands.register("claims", _claims_command)
    figures = sub.add_parser("figures", help="the paper's Figs. 3-18 reproduced: PNGs and docs/figures.md "
                                             "(needs matplotlib)",
                             description="Run a controller on the 8 trajectories of the arm and of the "
                                         "AUV and draw each in the paper's layout (its Figs. 3-18): the "
                                         "states against their setpoints, the inputs, and V (arm) or the "
                                         "xy path (AUV); write the page that shows them with each "
                                         "figure's numbers (about 30 s).")
    figures.add_argument("--controller", type=options.controller_name, default="flatness", metavar="NAME",
                         help="the controller drawn, built-in, installed or module:attribute (default: "
                              "flatness, the paper's)")
    figures.add_argument("--out", type=options.path("--out"), default=Path("results") / "figures",
                         metavar="DIR", help="folder of the PNGs (default: results/figures)")
    figures.add_argument("--page", type=options.path("--page"), default=Path("docs") / "figures.md",
                         metavar="PATH", help="the Markdown page to write (default: docs/figures.md)")
    figures.add_argument("--duration", type=options.positive("the duration", "[s]"), default=None,
                         metavar="S", help="simulated time per run [s] (default: each system's)")
    commands.register("figures", _figures_command)
    export = sub.add_parser(
        "export-fmu", help="a built-in law as an FMI 2.0 co-simulation FMU (needs pythonfmu)",
        description="Write an FMI 2.0 co-simulation FMU of a built-in law for one system, in flatloops' "
                    "variable convention (inputs x13[i], x46[i], p[i], v[i], a[i], outputs u[j]), so that "
                    "Simulink or Modelica runs it on a plant of its own; its gains and rate are fixed here "
                    "(pip install 'flatloops[fmi]').")
    export.add_argument("--controller", type=options.controller_name, default="flatness", metavar="NAME",
                        help="the law (default: flatness)")
    export.add_argument("--system", required=True, type=options.system_name, metavar="NAME",
                        help=f"the system it is for ({', '.join(SYSTEMS.keys())})")
    export.add_argument("--out", required=True, type=options.path("--out"), metavar="PATH.fmu",
                        help="the FMU to write")
    export.add_argument("--rate", type=options.positive("the control rate", "[Hz]"), default=DEFAULT_RATE,
                        metavar="HZ", help=f"the control rate it is for [Hz] (default: {DEFAULT_RATE:g})")
    export.add_argument("--k1", type=options.gain_list, default=None, metavar="K",
                        help="stage-1 gains [1/s] (default: the system's)")
    export.add_argument("--k2", type=options.gain_list, default=None, metavar="K",
                        help="stage-2 gains [1/s] (default: the system's)")
    export.add_argument("--param", type=options.parameter_list, default={}, metavar="NAME=V,...",
                        help="the law's parameters' defaults in the FMU (each stays tunable)")
    export.add_argument("--no-match", action="store_true", help="hand the gains to the law unmatched")
    commands.register("export-fmu", _export_fmu_command)
    conformance = (
        ("controller", options.controller_name, "Run a short noisy case twice on each system the controller "
         "declares: shapes, finiteness, determinism, and that it never changes the plant. Exit 1 when a "
         "check fails.", "check_controller"),
        ("estimator", options.estimator_name, "Run a short sensing case twice on each system the estimator "
         "declares, with flatness: shapes, finiteness, the covariance, determinism, that it never changes "
         "the plant, and batches equal to single runs. Exit 1 when a check fails.", "check_estimator"))
    for kind, parse, description, function in conformance:
        article = "an" if kind[0] in "aeiou" else "a"
        check = sub.add_parser(f"check-{kind}", help=f"conformance check of {article} {kind} of your own",
                               description=description)
        check.add_argument("spec", type=parse, metavar=kind.upper(),
                           help=f"{article} {kind} name or module:attribute")
        check.add_argument("--systems", type=options.system_list, default=None, metavar="A,B",
                           help="systems to check (default: those it declares, or all)")
        commands.register(f"check-{kind}", functools.partial(_conformance_command, function))
    thresholds = sub.add_parser(
        "check-thresholds", help="every case with CI thresholds, checked: what a user's CI runs",
        description="Run every case that bench/thresholds.json holds thresholds for (each trajectory's "
                    "nominal flatness run, and the CI matrix: every controller x scenario on one "
                    "trajectory per system) and check its metrics. Exit 1 when a case breaks them, "
                    "one line each.")
    thresholds.add_argument("--systems", type=options.system_list, default=list(SYSTEMS.keys()),
                            metavar="A,B", help="systems to check (default: all)")
    thresholds.add_argument("--jobs", type=options.whole("--jobs", 1), default=os.cpu_count() or 1,
                            metavar="N", help=f"parallel processes (default: {os.cpu_count() or 1})")
    _add_timeout(thresholds)
    commands.register("check-thresholds", _check_thresholds_command)
    return parser, commands


def main(argv: list[str] | None = None) -> int:
    """The command line (``python -m bench`` and the console script ``flatloops-bench``): the
    exit code. ``--debug`` anywhere on the line shows the full traceback of a controller's
    error (:mod:`flatloops.util.debug`); a closed output pipe (``| head``) ends quietly."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--debug" in argv:
        argv.remove("--debug")
        os.environ[debug.ENVIRONMENT] = "1"  # the suite's workers inherit it
    stdout = sys.stdout
    sys.stdout = _PipeSafe(stdout)
    try:
        return _main(argv)
    finally:
        sys.stdout = stdout


class _PipeSafe:
    """stdout that outlives its reader: once the pipe is closed (``| head``), what is printed
    goes to /dev/null, so the command still finishes its work and writes its files, and ends
    with its own exit code and no BrokenPipeError traceback."""

    def __init__(self, stream):
        self._stream = stream

    def _closed(self) -> None:
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), self._stream.fileno())
        except (OSError, ValueError):
            pass

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._closed()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._closed()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _main(argv: list[str]) -> int:
    try:
        parser, commands = _build_parser()
        if argv and not argv[0].startswith("-") and argv[0] not in commands:
            commands.get(argv[0])  # raises UnknownName listing the known ones
        args = parser.parse_args(argv)
        if args.list_systems or args.command is None:
            if not args.list_systems:
                parser.print_help()
                return EXIT_BAD_INPUT
            for name, system in SYSTEMS.items():
                print(f"{name:<6} {system.description}")
            print(f"{'suite':<6} run the controllers x scenarios x trajectories matrix, write a leaderboard")
            print(f"{'sweep':<6} rows over a grid or random samples of gains and scenario magnitudes")
            print(f"{'tune':<6} a controller's gains and parameters by CMA-ES, checked on held-out cases")
            print(f"{'learn':<6} train the learned controller's residual policy with PPO (needs sbx-rl)")
            print(f"{'plot':<6} PNG of controllers' tracking errors, or of a suite's rows (needs matplotlib)")
            print(f"{'perf':<6} measure the cost per control step")
            print(f"{'table':<6} Markdown table of the nominal metrics of every trajectory")
            print("convergence  each system's nominal error at its physics step, half and a quarter of it")
            print("compare      a paired comparison of two controllers over the same cases, with intervals")
            print("claims       the paper's claims measured one by one (writes docs/claims.md)")
            print("figures      the paper's Figs. 3-18 reproduced (writes docs/figures.md, needs matplotlib)")
            print("export-fmu   a built-in law as an FMI 2.0 co-simulation FMU (needs pythonfmu)")
            print("check-controller  conformance check of a controller of your own")
            print("check-estimator   conformance check of an estimator of your own")
            print("check-thresholds  every case with CI thresholds, checked (what a user's CI runs)")
            print()
            from flatloops.estimators import ESTIMATORS
            from flatloops.estimators.loading import entry_point_estimators

            print("controllers:")
            _list_factories(CONTROLLERS, entry_point_controllers(), 13, "--param", False,
                            "a controller of your own (see docs/own-controller.md)")
            print("scenarios (compose with +, e.g. mismatch+noise):")
            for name, scenario in SCENARIOS.items():
                print(f"  {name:<13} {scenario.description}")
            print("estimators (under --scenario sensing: --estimator NAME):")
            _list_factories(ESTIMATORS, entry_point_estimators(), 20, "--estimator-param", True,
                            "an estimator of your own (see docs/sensing.md)")
            return 0
        return commands.get(args.command)(args)
    except FlatloopsError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("bench: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
