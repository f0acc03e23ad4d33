"""``python -m bench plot``: figures as PNG (needs the optional extra ``flatloops[plot]``, i.e.
matplotlib).

- By default: the tracking error of controllers over time, one trajectory per system, nominal
  and perturbed (:data:`PANELS`), each controller run here (``--controllers``, any built-in,
  entry-point or ``module:attribute`` controller; default :data:`DEFAULT_CONTROLLERS`).
- ``--real-loop``: the models of the real loop (:mod:`bench.plot_real`).
- ``--sensing``: truth, readings and estimate per vehicle, the Panda's velocity estimates
  (:mod:`bench.plot_sensing`).
- ``--profiles``: the performance profiles of a suite's rows (``--results``, default
  results/suite), one panel per system (:mod:`bench.plot_profiles`).
- ``--results DIR``: the rows of a suite or sweep already run (``DIR/results.jsonl``): the
  median rms e13 of every controller in every scenario, one panel per system, whatever the
  controllers are (their labels as the rows give them).

Colours follow the order of the controllers in the figure, so any number of them can be drawn.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from flatloops.controllers import resolve
from flatloops.errors import InvalidParameter
from flatloops.runner.case import run_case
from flatloops.util.interrupts import deferred_interrupt
from flatloops.util.io import ensure_writable, temporary_path

PANELS = [("arm", 3, "nominal"), ("arm", 3, "mismatch"), ("auv", 3, "nominal"), ("auv", 3, "disturbance")]
DEFAULT_CONTROLLERS = ("flatness", "backstepping", "ctc", "pd")
#: dashed lines for the laws that coincide with flatness on the arm, so that all stay visible
STYLES = {"backstepping": "--", "ctc": ":"}


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InvalidParameter(
            "python -m bench plot needs matplotlib: pip install 'flatloops[plot]'") from None
    return plt


def colour(index: int) -> str:
    """The ``index``-th colour of matplotlib's default cycle (it repeats after ten)."""
    return f"C{index % 10}"


def plot(path: Path, controllers=DEFAULT_CONTROLLERS, duration: float | None = None) -> Path:
    """Error curves of ``controllers`` (labels or specs) on :data:`PANELS`; each controller is
    drawn on the panels whose system it supports. ``duration``: simulated time [s] (default:
    each system's)."""
    plt = _pyplot()
    specs = [resolve(c) for c in controllers]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    for ax, (system, traj, scenario) in zip(axes.flat, PANELS, strict=True):
        for i, spec in enumerate(specs):
            if not spec.supports(system):
                continue
            run = run_case(system, traj, duration, controller=spec, scenarios=(scenario,)).run
            stride = max(1, len(run.t) // 2000)
            ax.semilogy(run.t[::stride], np.abs(run.e13[::stride]).max(axis=1), STYLES.get(spec.label, "-"),
                        color=colour(i), label=spec.label, lw=1.4)
        unit = "rad" if system == "arm" else "m, rad"
        ax.set(title=f"{system}, trajectory {traj}, {scenario}", xlabel="t [s]",
               ylabel=f"max |e13| [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
    axes.flat[0].legend(loc="lower left")
    fig.suptitle("Tracking error (MuJoCo in the loop, 1 kHz; flatness, backstepping and ctc overlap "
                 "on the arm: the same law)")
    return _save(fig, plt, path)


def plot_results(folder: Path, path: Path) -> Path:
    """Median rms e13 per controller and scenario of the rows in ``folder`` (a suite's or a
    sweep's), one panel per system; runs that failed or have no steady part are left out of
    the medians (the leaderboard counts them)."""
    from flatloops.runner.results import RESULTS, read_results

    results = folder / RESULTS if folder.is_dir() else folder
    if not results.exists():
        raise InvalidParameter(f"--results {str(folder)!r}: no {RESULTS} there; give a suite's or a sweep's "
                               "--out folder")
    rows = read_results(results).rows
    if not rows:
        raise InvalidParameter(f"--results {str(folder)!r}: {results} has no rows")
    plt = _pyplot()
    systems = list(dict.fromkeys(r["system"] for r in rows))
    everyone = list(dict.fromkeys(r["controller"] for r in rows))  # one colour per controller throughout
    fig, axes = plt.subplots(len(systems), 1, figsize=(12, 3.2 * len(systems)), constrained_layout=True,
                             squeeze=False)
    for ax, system in zip(axes[:, 0], systems, strict=True):
        mine = [r for r in rows if r["system"] == system]
        scenarios = list(dict.fromkeys(r["scenario"] for r in mine))
        controllers = list(dict.fromkeys(r["controller"] for r in mine))
        width = 0.8 / len(controllers)
        for i, controller in enumerate(controllers):
            medians = []
            for scenario in scenarios:
                values = [r["metrics"]["rms_e13"] for r in mine
                          if (r["controller"], r["scenario"]) == (controller, scenario)
                          and r["status"] == "ok" and (r["metrics"] or {}).get("rms_e13") is not None]
                medians.append(float(np.median(values)) if values else np.nan)
            ax.bar(np.arange(len(scenarios)) + (i - (len(controllers) - 1) / 2) * width, medians, width,
                   color=colour(everyone.index(controller)), label=controller)
        ax.set_yscale("log")
        ax.set_xticks(np.arange(len(scenarios)), scenarios)
        ax.set(title=system, ylabel="median rms e13")
        ax.grid(True, axis="y", which="both", alpha=0.3)
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle(f"Median rms e13 by scenario ({results})")
    return _save(fig, plt, path)


def _save(fig, plt, path: Path, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` as PNG atomically (a temporary file renamed over it) and close it."""
    tmp = temporary_path(path)
    with deferred_interrupt():
        try:
            fig.savefig(tmp, dpi=dpi, format="png")
            tmp.replace(path)
        finally:
            plt.close(fig)
            tmp.unlink(missing_ok=True)
    return path


def main(args: argparse.Namespace) -> int:
    ensure_writable(args.out, "--out")  # before the 20 s of runs
    if getattr(args, "real_loop", False) or getattr(args, "sensing", False):
        if args.real_loop and args.sensing:
            raise InvalidParameter("--real-loop and --sensing draw different pages' figures: give one")
        if args.sensing:
            from bench.plot_sensing import figures
        else:
            from bench.plot_real import figures

        for path in figures(args.out.parent):
            print(f"figure: {path}")
        return 0
    if getattr(args, "profiles", False):
        from bench.plot_profiles import profiles_figure

        print(f"figure: {profiles_figure(args.results or Path('results') / 'suite', args.out)}")
        return 0
    if args.results is not None:
        if args.controllers is not None or args.duration is not None:
            raise InvalidParameter("--results draws the rows as they are; --controllers and --duration "
                                   "are for the curves run here: drop them")
        print(f"figure: {plot_results(args.results, args.out)}")
        return 0
    print(f"figure: {plot(args.out, args.controllers or DEFAULT_CONTROLLERS, args.duration)}")
    return 0
