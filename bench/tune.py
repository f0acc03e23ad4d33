"""``python -m bench tune``: a controller's gains and parameters searched with CMA-ES.

Each tuned name is searched between its bounds on a log scale (every tuned value is > 0): the
CMA-ES of the ``cma`` library (the ``tune`` extra) proposes ``--popsize`` points a generation
in the unit cube, each point runs on the tuning cases (``--scenarios`` x ``--trajs`` x seeds, on
the batched path, the suite's executors), and CMA-ES is told the log10 of each point's
objective (:func:`flatloops.runner.tuning.objective`). The rows go to ``OUT/results.jsonl`` as
they finish, so an interrupted search resumes (``--resume``): CMA-ES is deterministic given its
seed and what it is told, so the search is replayed from the rows and goes on where it stopped.
Then the starting point and the best point are run on held-out cases (``--holdout-trajs`` and
seeds the search never saw) into ``OUT/holdout/``, and ``OUT/tune.json``, ``OUT/tune.md`` and,
with matplotlib, ``OUT/tune.png`` (the search) are written.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flatloops.controllers import Setup, resolve
from flatloops.controllers.loading import check_parameters
from flatloops.errors import InvalidParameter
from flatloops.runner.rows import point_key
from flatloops.runner.sim import check_timing
from flatloops.runner.sweeps import GAINS
from flatloops.runner.tuning import (
    FAILED,
    objective,
    run_tuning_case,
    run_tuning_cases,
    tuning_cases,
    tuning_conditions,
)
from flatloops.scenarios import is_random
from flatloops.systems import SYSTEMS
from flatloops.util.io import write_json, write_text

REPORT, FIGURE, SUMMARY = "tune.md", "tune.png", "tune.json"
#: the default bounds of a tuned name: its default divided and multiplied by this
SPAN = 10.0


def _value(x: float) -> float:
    return float(f"{x:.6g}")  # what the rows, the keys and the command line carry


def tuned_names(text: str, system, spec) -> list[str]:
    """The names of ``--params``: gains of the system's stages, or parameters the controller
    declares with a numeric default; refused in one line otherwise."""
    names = [n.strip() for n in text.split(",")]
    if any(not n for n in names) or len(set(names)) != len(names):
        raise InvalidParameter(f"--params {text!r}: give distinct names separated by commas")
    gains = [f"k{i}" for i in range(1, system.stages + 1)]
    for name in names:
        if name in GAINS:
            if name not in gains:
                raise InvalidParameter(
                    f"--params: {name} is not a gain of {system.name} "
                    f"({system.stages} stages: {', '.join(gains)})"
                )
        elif name not in spec.parameters:
            known = ", ".join(gains + sorted(spec.parameters))
            raise InvalidParameter(f"--params: {spec.label} has no parameter {name!r}; known: {known}")
        elif spec.parameters[name].choices:
            raise InvalidParameter(
                f"--params: {name} is a word ({', '.join(spec.parameters[name].choices)}), "
                "not a number to tune; give it with --param"
            )
    return names


def default_point(names, system, spec, fixed: dict, rate: float) -> dict:
    """The system's default gains (the first axis) and the parameters' defaults."""
    setup = Setup.of(system, rate=rate, params=fixed)
    stages = system.default_gains().stages
    point = {}
    for name in names:
        if name in GAINS:
            point[name] = float(stages[int(name[1:]) - 1][0])
        else:
            point[name] = float(spec.parameters[name].value(name, setup, checked=False))
    return point


def _bounds(names, start: dict, ranges: dict, spec, system, fixed: dict) -> dict[str, tuple[float, float]]:
    for name in ranges:
        if name not in names:
            raise InvalidParameter(f"--range {name}: not a tuned name (--params {','.join(names)})")
    bounds = {}
    for name in names:
        low, high = ranges.get(name, (start[name] / SPAN, start[name] * SPAN))
        if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
            raise InvalidParameter(
                f"--range {name}={low:g}:{high:g} is empty or not positive: tuning searches "
                "0 < LOW < HIGH (on a log scale)"
            )
        if name not in GAINS:
            for end in (low, high):  # the parameter's own check, on the system it runs on
                check_parameters([spec], [system.name], {**fixed, name: end})
        bounds[name] = (low, high)
    return bounds


def _to_unit(point: dict, bounds: dict) -> list[float]:
    return [math.log(point[n] / lo) / math.log(hi / lo) for n, (lo, hi) in bounds.items()]


def _from_unit(x, bounds: dict) -> dict:
    return {
        n: _value(lo * (hi / lo) ** min(max(float(v), 0.0), 1.0))
        for v, (n, (lo, hi)) in zip(list(x)[: len(bounds)], bounds.items(), strict=True)
    }


def run_tune(args: argparse.Namespace) -> int:
    try:
        import cma
    except ImportError:
        raise InvalidParameter('tune needs the cma library: pip install "flatloops[tune]"') from None
    from bench.suite import execute, read_rows
    from bench.sweep import parse_ranges
    from flatloops.runner.rows import case_key

    system = SYSTEMS.get(args.system)
    spec = resolve(args.controller)
    spec.check_system(system.name)
    fixed = args.param or {}
    check_parameters([spec], [system.name], fixed)
    names = tuned_names(args.params, system, spec)
    rate = 1000.0
    start = default_point(names, system, spec, fixed, rate)
    for name, value in args.start.items():
        if not isinstance(value, float):
            raise InvalidParameter(f"--start {name}={value}: a tuned value is a number")
        if name not in names:
            raise InvalidParameter(f"--start {name}: not a tuned name (--params {','.join(names)})")
        start[name] = value
    bounds = _bounds(names, start, parse_ranges(args.range), spec, system, fixed)
    for name, value in start.items():
        low, high = bounds[name]
        if not low <= value <= high:
            raise InvalidParameter(f"--start {name}={value:g} is outside its range {low:g}:{high:g}")
    start = {n: _value(v) for n, v in start.items()}
    holdout = args.holdout_trajs or [n for n in system.trajectories.keys() if n not in args.trajs]
    overlap = sorted(set(holdout) & set(args.trajs))
    if overlap:
        raise InvalidParameter(
            f"--holdout-trajs {overlap} are also tuned on (--trajs): held out means unseen"
        )
    if not holdout:
        raise InvalidParameter("no trajectory is left to hold out: give fewer --trajs or --holdout-trajs")
    duration = system.duration if args.duration is None else args.duration
    check_timing(duration, rate, system.n)
    if duration <= system.steady_after:
        raise InvalidParameter(
            f"--duration {duration:g} s has no steady part ({system.name}'s begins at "
            f"{system.steady_after:g} s): the objective would have no error to score"
        )
    search = {
        "system": system.name,
        "controller": spec.label,
        "params": names,
        "bounds": {n: list(b) for n, b in bounds.items()},
        "start": start,
        "scenarios": args.scenarios,
        **({"estimator": args.estimator} if getattr(args, "estimator", None) else {}),
        "trajs": args.trajs,
        "seeds": args.seeds,
        "objective": args.objective,
        "alpha": args.alpha,
        "effort_weight": args.effort_weight,
        "generations": args.generations,
        "popsize": args.popsize,
        "sigma": args.sigma,
        "search_seed": args.search_seed,
        **({"fixed": fixed} if fixed else {}),
    }
    settings = {
        "duration": args.duration,
        "rate": rate,
        "k1": None,
        "k2": None,
        "match": True,
        "tune": search,
    }
    out = Path(args.out)

    def score(rows_by_point: dict, point: dict) -> float:
        return objective(rows_by_point[point_key(point)], args.objective, args.alpha, args.effort_weight)

    matrices: dict[Path, list[dict]] = {}  # every case so far, per folder: one growing matrix each
    stored: dict[Path, list[dict]] = {}  # the rows each folder holds
    resume = args.resume

    def run(points: list[dict], folder: Path, trajs, seeds: range, what: str) -> dict | None:
        cases = [
            c
            for c in tuning_cases(system.name, spec, points, args.scenarios, trajs, seeds.stop, fixed,
                                  getattr(args, "estimator", None))
            if c["seed"] >= seeds.start
        ]
        matrix = matrices.setdefault(folder, [])
        matrix += cases
        kept = stored.get(folder)
        if kept is None:  # what a resumed search finds: replayed without running while it lasts
            results = folder / "results.jsonl"
            kept = stored[folder] = read_rows(results) if resume and results.exists() else []
        keys = {case_key(r) for r in kept}
        if all(case_key(c) in keys for c in cases):
            rows = kept
        else:
            args.resume = resume or len(matrix) > len(cases)  # a later generation extends its own rows
            rows = execute(
                folder, matrix, settings, args, run_tuning_case, what, run_tuning_cases, tuning_conditions
            )
            if rows is None:
                return None
            stored[folder] = rows
        by_point: dict[str, list[dict]] = {}
        for row in rows:
            by_point.setdefault(point_key(row["point"]), []).append(row)
        return by_point

    options = {"bounds": [0.0, 1.0], "seed": args.search_seed + 1, "verbose": -9}
    if args.popsize:
        options["popsize"] = args.popsize
    # one tuned name: a second coordinate the points ignore (cma's bounded search fails in 1-D)
    x0 = _to_unit(start, bounds) + ([0.5] if len(bounds) == 1 else [])
    es = cma.CMAEvolutionStrategy(x0, args.sigma, options)
    evaluated: list[dict] = []  # {"generation", "point", "objective"}, in order
    seeds = range(0, args.seeds)
    points = [start]
    for generation in range(args.generations + 1):
        if generation:
            xs = es.ask()
            points = [_from_unit(x, bounds) for x in xs]
        rows = run(points, out, args.trajs, seeds, "tune")
        if rows is None:
            return 130
        values = [score(rows, p) for p in points]
        evaluated += [
            {"generation": generation, "point": p, "objective": v}
            for p, v in zip(points, values, strict=True)
        ]
        if generation:
            es.tell(xs, [math.log10(v) for v in values])
        best = min(evaluated, key=lambda e: e["objective"])
        print(
            f"tune: generation {generation}/{args.generations}: best objective {best['objective']:.4g} at "
            f"{_point_text(best['point'])}",
            file=sys.stderr,
            flush=True,
        )
    best = min(evaluated, key=lambda e: e["objective"])
    held = (
        range(args.seeds, 2 * args.seeds) if any(is_random(s, system.name) for s in args.scenarios) else seeds
    )
    rows = run([start, best["point"]], out / "holdout", holdout, held, "tune (held out)")
    if rows is None:
        return 130
    summary = {
        "search": search,
        "start": {"point": start, "tuning": evaluated[0]["objective"], "holdout": score(rows, start)},
        "best": {
            "point": best["point"],
            "generation": best["generation"],
            "tuning": best["objective"],
            "holdout": score(rows, best["point"]),
        },
        "holdout": {"trajs": holdout, "seeds": [held.start, held.stop - 1]},
        "command": give_back(best["point"]),
        "evaluations": evaluated,
    }
    write_json(out / SUMMARY, summary)
    write_text(out / REPORT, report(summary))
    print(f"tune: {len(evaluated)} points on {len(args.trajs)} trajectories; held out on {holdout}")
    print(f"  {'objective':<34} {'tuning':>12} {'held out':>12}")
    for label in ("start", "best"):
        print(
            f"  {label + ' ' + _point_text(summary[label]['point']):<34} {summary[label]['tuning']:12.4g} "
            f"{summary[label]['holdout']:12.4g}"
        )
    print(f"use it: python -m bench {system.name} --traj N --controller {spec.label} {summary['command']}")
    print(f"results: {out / 'results.jsonl'}\nreport: {out / REPORT}\nsummary: {out / SUMMARY}")
    try:
        figure(summary, out / FIGURE)
        print(f"figure: {out / FIGURE}")
    except ImportError:
        print('tune: no figure (matplotlib is not installed: pip install "flatloops[plot]")', file=sys.stderr)
    return 0


def _point_text(point: dict) -> str:
    return ",".join(f"{n}={v:g}" for n, v in point.items())


def give_back(point: dict) -> str:
    """The command-line options that run ``point``: ``--k1 V --k2 V --param NAME=V,...``."""
    gains = " ".join(f"--{n} {v:g}" for n, v in point.items() if n in GAINS)
    params = ",".join(f"{n}={v:g}" for n, v in point.items() if n not in GAINS)
    return " ".join(part for part in (gains, f"--param {params}" if params else "") if part)


def report(summary: dict) -> str:
    """``OUT/tune.md``: the search, the start and the best on the tuning and held-out cases, and
    the best objective of each generation."""
    s = summary["search"]
    lines = [
        f"# flatloops tune: {s['controller']} on {s['system']}",
        "",
        f"CMA-ES over {', '.join(s['params'])} (log scale, bounds "
        + ", ".join(f"{n} {lo:g}:{hi:g}" for n, (lo, hi) in s["bounds"].items())
        + f"), {s['generations']} generations; objective: {s['objective']}"
        + (f" (alpha {s['alpha']:g})" if s["objective"] == "cvar" else "")
        + f" of rms_e13 over scenarios {', '.join(s['scenarios'])}, trajectories {s['trajs']}, "
        f"{s['seeds']} seed(s); a failed run counts as {FAILED:g}"
        + (f"; + {s['effort_weight']:g} x median effort" if s["effort_weight"] else "")
        + ".",
        "",
        "| point | values | tuning cases | held-out cases |",
        "|---|---|---|---|",
    ]
    for label in ("start", "best"):
        part = summary[label]
        lines.append(
            f"| {label} | {_point_text(part['point'])} | {part['tuning']:.4g} | {part['holdout']:.4g} |"
        )
    lines += [
        "",
        f"Held out: trajectories {summary['holdout']['trajs']}, seeds {summary['holdout']['seeds']}.",
        f"Use it: `--controller {s['controller']} {summary['command']}`.",
        "",
        "| generation | best objective in it | best so far |",
        "|---|---|---|",
    ]
    so_far = math.inf
    for generation in range(s["generations"] + 1):
        values = [e["objective"] for e in summary["evaluations"] if e["generation"] == generation]
        so_far = min(so_far, *values)
        lines.append(f"| {generation} | {min(values):.4g} | {so_far:.4g} |")
    return "\n".join(lines) + "\n"


def figure(summary: dict, path: Path) -> None:
    """``OUT/tune.png``: every evaluated point's objective, and the best so far (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flatloops.util.io import temporary_path

    values = [e["objective"] for e in summary["evaluations"]]
    best = [min(values[: i + 1]) for i in range(len(values))]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.semilogy(range(len(values)), values, ".", color="0.6", label="each point")
    ax.semilogy(range(len(values)), best, "-", color="C0", label="best so far")
    ax.set_xlabel("evaluation (point 0: the start)")
    ax.set_ylabel(f"{summary['search']['objective']} rms_e13")
    ax.set_title(f"tune: {summary['search']['controller']} on {summary['search']['system']}")
    ax.legend()
    fig.tight_layout()
    tmp = temporary_path(path)
    fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    tmp.replace(path)
