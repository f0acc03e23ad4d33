"""``python -m bench sweep``: the suite's rows over a grid or random samples of gains and
scenario magnitudes (:mod:`flatloops.runner.sweeps`), on the local pool or Ray, resumable like the
suite; then ``OUT/sweep.md`` (robustness tables: median rms e13 against each swept value per
controller, and the value at which each first fails; k1 x k2 heat maps) and, with matplotlib,
``OUT/sweep.png``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from bench.leaderboard import made_with
from bench.suite import execute, exit_code
from flatloops.controllers import CONTROLLERS, resolve
from flatloops.controllers.loading import check_parameters, declared_parameters
from flatloops.errors import InvalidParameter
from flatloops.runner.sim import DEFAULT_RATE, check_timing
from flatloops.runner.sweeps import (
    GAINS,
    MAGNITUDES,
    conditions_of,
    grid_points,
    point_conditions,
    random_points,
    run_point,
    run_points,
    sweep_cases,
)
from flatloops.systems import SYSTEMS
from flatloops.util.io import write_text

REPORT, FIGURE = "sweep.md", "sweep.png"


def _name(text: str) -> str:
    if not text:
        raise InvalidParameter(f"a swept name is empty; known: {', '.join(GAINS)}, "
                               f"{', '.join(MAGNITUDES.keys())} and the controllers' parameters")
    return text


def check_names(names, specs) -> None:
    """Refuse a swept name that is neither a gain, a magnitude nor a parameter that every swept
    controller declares (one line naming it and what is known)."""
    for name in names:
        if name in GAINS or name in MAGNITUDES:
            continue
        lacking = [spec.label for spec in specs if name not in spec.parameters]
        if len(lacking) == len(specs):
            raise InvalidParameter(f"{name!r} cannot be swept; known: {', '.join(GAINS)}, "
                                   f"{', '.join(MAGNITUDES.keys())}, and the controllers' parameters "
                                   f"({declared_parameters(specs)})")
        if lacking:
            verb = "does" if len(lacking) == 1 else "do"
            raise InvalidParameter(f"parameter {name!r} cannot be swept with "
                                   f"{', '.join(map(repr, lacking))}, which {verb} not declare it; sweep "
                                   "it with the controllers that do")


def check_parameter_values(specs, systems, values: dict[str, list[float]], fixed: dict) -> None:
    """Refuse a swept parameter's value (each grid value, each end of a range) that a
    controller's own check refuses on a system it runs on (with the fixed ones beside it)."""
    for name, options in values.items():
        if name not in GAINS and name not in MAGNITUDES:
            for value in options:
                check_parameters(specs, systems, {**fixed, name: value})


def units_of(names, specs) -> dict[str, str]:
    """Each swept name's unit: 1/s for a gain, a magnitude's, else the declaring controller's."""
    out = {}
    for name in names:
        if name in GAINS:
            out[name] = "1/s"
        elif name in MAGNITUDES:
            out[name] = MAGNITUDES.get(name).unit
        else:
            out[name] = next((spec.parameters[name].unit for spec in specs if name in spec.parameters), "")
    return out


def parse_grid(entries: list[str]) -> dict[str, list[float]]:
    """``["k1=1,2,5", "payload_mass=0,0.1"]`` -> ``{"k1": [1, 2, 5], ...}``."""
    grid: dict[str, list[float]] = {}
    for entry in entries:
        name, sep, values = entry.partition("=")
        name = _name(name.strip())
        if not sep or not values.strip():
            raise InvalidParameter(f"--grid {entry!r} is not NAME=V1,V2,... (e.g. payload_mass=0,0.1,0.2)")
        if name in grid:
            raise InvalidParameter(f"--grid names {name!r} twice; give each once")
        try:
            grid[name] = [float(v) for v in values.split(",")]
        except ValueError:
            raise InvalidParameter(f"--grid {entry!r}: every value must be a number") from None
        if len(set(grid[name])) != len(grid[name]):
            raise InvalidParameter(f"--grid {entry!r} gives a value twice")
    return grid


def parse_ranges(entries: list[str]) -> dict[str, tuple[float, float]]:
    """``["k1=1:10"]`` -> ``{"k1": (1.0, 10.0)}``."""
    ranges = {}
    for entry in entries:
        name, sep, span = entry.partition("=")
        name = _name(name.strip())
        lo, colon, hi = span.partition(":")
        try:
            low, high = float(lo), float(hi)
        except ValueError:
            raise InvalidParameter(f"--range {entry!r} is not NAME=LOW:HIGH (e.g. k1=1:10)") from None
        if not sep or not colon or not low < high:
            raise InvalidParameter(f"--range {entry!r} is not NAME=LOW:HIGH with LOW < HIGH")
        if name in ranges:
            raise InvalidParameter(f"--range names {name!r} twice; give each once")
        ranges[name] = (low, high)
    return ranges


def run_sweep(args: argparse.Namespace) -> int:
    if bool(args.grid) == bool(args.random):
        raise InvalidParameter("give either --grid NAME=V1,V2,... (a grid) or --random N with --range "
                               "NAME=LOW:HIGH (random samples)")
    specs = [resolve(c) for c in args.controllers]
    fixed = getattr(args, "param", None) or {}
    check_parameters(specs, args.systems, fixed)
    if args.random:
        if not args.range:
            raise InvalidParameter("--random needs at least one --range NAME=LOW:HIGH")
        ranges = parse_ranges(args.range)
        _check_swept(ranges, fixed, specs, args.systems)
        points = random_points(ranges, args.random, args.sample_seed)
        spec = {"ranges": {k: list(v) for k, v in ranges.items()}, "samples": args.random,
                "sample_seed": args.sample_seed}
    else:
        if args.range:
            raise InvalidParameter("--range goes with --random; a grid takes --grid only")
        grid = parse_grid(args.grid)
        _check_swept(grid, fixed, specs, args.systems)
        points = grid_points(grid)
        spec = {"grid": grid}
    for name in args.systems:
        system = SYSTEMS.get(name)
        conditions_of(name, points[0])  # a magnitude that does not apply to a system: refused now
        rates = [p.get("rate", DEFAULT_RATE) for p in points]
        check_timing(system.duration if args.duration is None else args.duration, min(rates), system.n)
    cases = sweep_cases(args.systems, specs, points, args.trajs, args.seeds, fixed,
                        getattr(args, "estimator", None))
    if not cases:
        raise InvalidParameter("the sweep is empty: no controller supports the systems given")
    settings = {"duration": args.duration, "rate": DEFAULT_RATE, "k1": None, "k2": None, "match": True,
                "sweep": spec, **({"params": fixed} if fixed else {})}
    out = Path(args.out)
    rows = execute(out, cases, settings, args, run_point, "sweep", run_points, point_conditions)
    if rows is None:
        return 130
    swept = list(spec.get("grid") or spec["ranges"])
    units = units_of(swept, specs)
    write_text(out / REPORT, "# flatloops sweep\n\n" + made_with(rows) + "\n" + report(rows, swept, units))
    print(f"results: {out / 'results.jsonl'}\nreport: {out / REPORT}")
    if args.parquet:
        from flatloops.runner.results import write_parquet

        print(f"parquet: {write_parquet(out)}")
    try:
        figure(rows, swept, out / FIGURE, units)
        print(f"figure: {out / FIGURE}")
    except ImportError:
        print('sweep: no figure (matplotlib is not installed: pip install "flatloops[plot]")',
              file=sys.stderr)
    return exit_code(rows)


def _check_swept(values: dict, fixed: dict, specs, systems) -> None:
    """The swept names and, for parameters, their values (a range by its two ends)."""
    check_names(values, specs)
    both = sorted(set(values) & set(fixed))
    if both:
        raise InvalidParameter(f"parameter {both[0]!r} is both swept and held fixed (--param); give it once")
    check_parameter_values(specs, systems, {k: list(v) for k, v in values.items()}, fixed)


def _good(runs: list[dict]) -> list[float]:
    """rms e13 of the runs that ended well (ok, with a steady part)."""
    return [r["metrics"]["rms_e13"] for r in runs
            if r["status"] == "ok" and r["metrics"] and r["metrics"]["rms_e13"] is not None]


def _fmt(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.3g}"


#: more distinct values of a swept name than this (random samples) are put in BINS bins
MAX_VALUES, BINS = 12, 8


def binning(rows: list[dict], name: str):
    """A function from a value of ``name`` to the value it is reported at: itself for a grid
    (at most MAX_VALUES distinct values), else the centre of its bin among BINS of equal width
    over the sampled range (random samples); and whether it bins."""
    values = sorted({row["point"][name] for row in rows})
    if len(values) <= MAX_VALUES:
        return (lambda v: v), False
    lo, hi = values[0], values[-1]
    width = (hi - lo) / BINS

    def centre(v: float) -> float:
        index = min(int((v - lo) / width), BINS - 1)
        return float(lo + (index + 0.5) * width)

    return centre, True


def curves(rows: list[dict], name: str) -> dict[tuple[str, str], dict[float, tuple[float, float]]]:
    """Per (system, controller), per value of ``name`` (per bin centre for random samples,
    :func:`binning`): (median rms e13 of the runs that ended well, the fraction of runs that did
    not)."""
    at, _ = binning(rows, name)
    groups: dict[tuple[str, str], dict[float, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        groups[(row["system"], row["controller"])][at(row["point"][name])].append(row)
    out = {}
    for key, by_value in groups.items():
        out[key] = {}
        for value in sorted(by_value):
            runs = by_value[value]
            good = _good(runs)
            median = float(np.median(good)) if good else float("inf")
            out[key][value] = (median, 1.0 - len(good) / len(runs))
    return out


def report(rows: list[dict], swept: list[str], units: dict[str, str] | None = None) -> str:
    """Markdown: for each swept name, median rms e13 per value and controller and the first value
    at which more than half of a controller's runs fail; k1 x k2 heat maps when both are swept.
    ``units``: each swept name's (default: :func:`units_of` with the built-in controllers)."""
    units = units or units_of(swept, [resolve(name) for name in CONTROLLERS.keys()])
    parts = []
    for name in swept:
        unit = units[name]
        table = curves(rows, name)
        values = sorted({v for c in table.values() for v in c})
        _, binned = binning(rows, name)
        what = f" (random samples in {BINS} bins of equal width: their centres)" if binned else ""
        head = "| system | controller | " + " | ".join(f"{v:.4g}" for v in values) + " | first fails at |"
        rule = "|---|---|" + "---|" * (len(values) + 1)
        lines = [f"#### median rms e13 against {name} [{unit}]{what}\n", head, rule]
        for (system, controller), curve in sorted(table.items()):
            cells = [_fmt(curve[v][0]) if v in curve else "" for v in values]
            failing = [v for v in values if v in curve and curve[v][1] > 0.5]
            lines.append(f"| {system} | {controller} | " + " | ".join(cells)
                         + f" | {f'{failing[0]:.4g}' if failing else 'never'} |")
        parts.append("\n".join(lines) + "\n")
    if {"k1", "k2"} <= set(swept):
        for (system, controller), heat in sorted(heat_maps(rows).items()):
            k1s, k2s = sorted({a for a, _ in heat}), sorted({b for _, b in heat})
            lines = [f"#### {system}, {controller}: median rms e13, k1 (rows) x k2 (columns) [1/s]\n",
                     "| k1 \\ k2 | " + " | ".join(f"{b:.4g}" for b in k2s) + " |",
                     "|---|" + "---|" * len(k2s)]
            for a in k1s:
                cells = " | ".join(_fmt(heat.get((a, b), float("nan"))) for b in k2s)
                lines.append(f"| {a:.4g} | {cells} |")
            parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def heat_maps(rows: list[dict]) -> dict[tuple[str, str], dict[tuple[float, float], float]]:
    """Per (system, controller): the median rms e13 at each (k1, k2) (inf where most runs fail;
    bin centres for random samples, :func:`binning`; empty bins are left out)."""
    groups: dict[tuple[str, str], dict[tuple[float, float], list[dict]]] = defaultdict(
        lambda: defaultdict(list))
    at1, _ = binning(rows, "k1")
    at2, _ = binning(rows, "k2")
    for row in rows:
        cell = (at1(row["point"]["k1"]), at2(row["point"]["k2"]))
        groups[(row["system"], row["controller"])][cell].append(row)
    out = {}
    for key, cells in groups.items():
        out[key] = {}
        for cell, runs in cells.items():
            good = _good(runs)
            out[key][cell] = float(np.median(good)) if 2 * len(good) > len(runs) else float("inf")
    return out


def figure(rows: list[dict], swept: list[str], path: Path, units: dict[str, str]) -> None:
    """Robustness curves (median rms e13 against each swept value, per controller; a cross where
    most runs fail), written atomically to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flatloops.util.io import temporary_path

    fig, axes = plt.subplots(1, len(swept), figsize=(5 * len(swept), 3.8), squeeze=False)
    for ax, name in zip(axes[0], swept, strict=True):
        for (system, controller), curve in sorted(curves(rows, name).items()):
            values = sorted(curve)
            medians = [curve[v][0] for v in values]
            ax.plot(values, medians, marker="o", label=f"{system} {controller}")
            failed = [v for v in values if curve[v][1] > 0.5]
            if failed:
                finite = [m for m in medians if math.isfinite(m)]
                ax.plot(failed, [max(finite, default=1.0)] * len(failed), "x", color="red")
        ax.set_xlabel(f"{name} [{units[name]}]")
        ax.set_ylabel("median rms e13")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    tmp = temporary_path(path)
    fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    tmp.replace(path)
