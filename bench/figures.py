"""``python -m bench figures``: the paper's figures reproduced (its Figs. 3-18), with MuJoCo in the
loop, and the page that shows them (docs/figures.md).

One figure per trajectory of each case study, in the paper's layout: (a) the states x1-x6 (blue)
against their setpoints (red: the reference x13^d for x1-x3, the virtual control x46* for x4-x6,
which the successive loops make the next stage's setpoint); (b) the inputs u1-u3 and, for the arm,
the Lyapunov function V of Eq. 45 (Figs. 3-10), for the AUV its path in the xy plane against the
desired one (Figs. 11-18). Any controller can be drawn so (``--controller``); flatness is the
paper's.

The page states, under each figure, what the figure shows in numbers (each state's rms error over
the steady part, the peak inputs, V's start and end, the settling time): a test regenerates the
page and compares it with the committed one. The PNGs are drawn from the same runs; their bytes
depend on matplotlib and its fonts, so they are not compared (a test holds the drawn lines to the
run's arrays instead). Needs matplotlib (``flatloops[plot]``).
"""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flatloops.controllers import resolve
from flatloops.runner.case import run_case
from flatloops.runner.metrics import axis_rms, settling_time
from flatloops.runner.sim import Run
from flatloops.systems import SYSTEMS
from flatloops.util.io import write_text

#: the paper's figure numbers: (figure, system, trajectory)
FIGURES = tuple((3 + i, "arm", 1 + i) for i in range(8)) + tuple((11 + i, "auv", 1 + i) for i in range(8))
PAGE = Path("docs") / "figures.md"  #: the page, in the checkout the command runs in
OUT = Path("results") / "figures"  #: where the PNGs go
POINTS = 4000  #: samples drawn per curve at most (a run has 10,001 or 40,001)
SETPOINT, REAL = "tab:red", "tab:blue"  #: the paper's colours
DPI = 80  #: 16 figures of 960 x 576 pixels, about 1.7 MB in all


@dataclass(frozen=True)
class Figure:
    """One of the paper's figures: its number, case and the run it draws."""

    number: int
    system: str
    trajectory: int
    controller: str
    run: Run

    @property
    def file_name(self) -> str:
        tail = "" if self.controller == "flatness" else f"-{self.controller}"
        return f"paper-fig{self.number:02d}-{self.system}-{self.trajectory}{tail}.png"


def runs(controller="flatness", duration: float | None = None) -> list[Figure]:
    """Every figure's run: ``controller`` (any spec :func:`~flatloops.controllers.resolve` takes)
    on each trajectory of the arm and the AUV, nominal, at the defaults (1 kHz, the system's gains
    and duration unless ``duration`` [s] is given). A system the controller does not support is
    left out."""
    spec = resolve(controller)
    return [Figure(number, system, traj, spec.label,
                   run_case(system, traj, duration, controller=spec).run)
            for number, system, traj in FIGURES if spec.supports(system)]


def _strided(run: Run) -> slice:
    return slice(None, None, max(1, len(run.t) // POINTS))


def draw(figure: Figure):
    """The matplotlib figure of ``figure`` in the paper's layout (see the module); the caller
    saves and closes it."""
    from bench.plot import _pyplot

    plt = _pyplot()
    run, system = figure.run, SYSTEMS.get(figure.system)
    s = _strided(run)
    fig = plt.figure(figsize=(12, 7.2), constrained_layout=True)
    grid = fig.add_gridspec(3, 4)
    real = np.hstack([run.x13, run.x46])
    setpoint = np.hstack([run.x13_ref, run.x46_star])
    labels = system.x13_labels + system.x46_labels
    for i in range(6):
        ax = fig.add_subplot(grid[i % 3, i // 3])
        ax.plot(run.t[s], setpoint[s, i], color=SETPOINT, lw=1.2, label="setpoint")
        ax.plot(run.t[s], real[s, i], color=REAL, lw=1.0, ls="--", label="real")
        ax.set_ylabel(f"x{i + 1}: {labels[i]}", fontsize="small")
        ax.grid(True, alpha=0.3)
        if i % 3 == 2:
            ax.set_xlabel("t [s]")
    fig.axes[0].legend(fontsize="x-small", loc="best")
    for i in range(3):
        ax = fig.add_subplot(grid[i, 2])
        ax.plot(run.t[s], run.u[s, i], color=REAL, lw=1.0)
        ax.set_ylabel(f"u{i + 1}: {system.u_labels[i]}", fontsize="small")
        ax.grid(True, alpha=0.3)
    fig.axes[-1].set_xlabel("t [s]")
    ax = fig.add_subplot(grid[:, 3])
    if figure.system == "arm":
        ax.semilogy(run.t[s], np.maximum(run.lyapunov[s], 1e-300), color=SETPOINT, lw=1.2)
        ax.set(xlabel="t [s]", ylabel="V (Eq. 45)", title="Lyapunov function")
    else:
        ax.plot(run.x13_ref[s, 0], run.x13_ref[s, 1], color=SETPOINT, lw=1.2, label="desired")
        ax.plot(run.x13[s, 0], run.x13[s, 1], color=REAL, lw=1.0, ls="--", label="real")
        # a setpoint's path is one point: the ends are marked
        ax.plot(*run.x13_ref[-1, :2], "x", color=SETPOINT, ms=8, label="desired at the end")
        ax.plot(*run.x13[0, :2], "o", color=REAL, ms=4, label="start")
        ax.set(xlabel="x [m]", ylabel="y [m]", title="xy plane", aspect="equal")
        ax.legend(fontsize="x-small", loc="best")
    ax.grid(True, which="both", alpha=0.3)
    what = "arm" if figure.system == "arm" else "underwater vehicle"
    fig.suptitle(f"Fig. {figure.number}: trajectory {figure.trajectory} of the 3-DOF {what}, "
                 f"{figure.controller} (MuJoCo in the loop, {run.rate:g} Hz)")
    return fig


def _unit(label: str) -> str:
    """``"q1 [rad]"`` -> ``"rad"``."""
    return label.split("[", 1)[1].rstrip("]")


def _numbers(figure: Figure) -> str:
    """What the figure shows, in one Markdown paragraph."""
    run, system = figure.run, SYSTEMS.get(figure.system)
    if run.status != "ok":
        why = f" at t = {run.failure.t:.3g} s: {run.failure.reason}" if run.failure is not None else ""
        return f"The run ended `{run.status}`{why}."
    units = [_unit(label) for label in system.x13_labels + system.x46_labels]
    rms = axis_rms(run, system.steady_after)
    if rms is not None:
        errors = (f"rms error over the steady part (t >= {system.steady_after:g} s): "
                  + ", ".join(f"x{i + 1} {v:.2g} {u}" for i, (v, u)
                              in enumerate(zip(rms, units, strict=True))))
    else:
        errors = f"no steady part (the run ends before t = {system.steady_after:g} s)"
    peak = np.abs(run.u).max(axis=0)
    settled = settling_time(run.t, run.e13)
    settle = "never settled" if settled is None else f"settled at {settled:.3g} s"
    return (errors + "; peak inputs: " + ", ".join(f"u{i + 1} {v:.3g} {_unit(label)}" for i, (v, label)
                                             in enumerate(zip(peak, system.u_labels, strict=True)))
            + f"; V from {run.lyapunov[0]:.3g} to {run.lyapunov[-1]:.2g}; {settle} (2 % band).")


def page(figures: list[Figure], images: Path, page_path: Path = PAGE) -> str:
    """The Markdown page of ``figures`` whose PNGs are in ``images``, linked relative to
    ``page_path``."""
    controller = figures[0].controller if figures else "flatness"
    link = Path(os.path.relpath(images, page_path.parent)).as_posix()
    lines = ["# The paper's figures, reproduced",
             "",
             "Figs. 3-18 of the paper, each trajectory of the 3-link arm and of the 3-DOF underwater "
             f"vehicle tracked by `{controller}` with MuJoCo in the loop (1 kHz, the default gains and "
             "durations, nominal), in the paper's layout: (a) the states x1-x6 (blue, dashed) against "
             "their setpoints (red: the reference for x1-x3, the virtual control x46* of the first loop "
             "for x4-x6); (b) the inputs u1-u3 and, for the arm, the Lyapunov function V (log scale), "
             "for the AUV its path in the xy plane against the desired one. Made by `python -m bench "
             "figures`; the numbers under each figure are of the same run, and `tests/test_figures.py` "
             "regenerates them and compares them with this page. The claims these figures support are "
             "measured on [the claims page](claims.md).",
             ""]
    for figure in figures:
        what = "arm" if figure.system == "arm" else "underwater vehicle"
        second = "the Lyapunov function V" if figure.system == "arm" else "the path in the xy plane"
        lines += [f"## Figure {figure.number}: trajectory {figure.trajectory} of the {what}",
                  "",
                  f"![Fig. {figure.number}: (a) x1-x6 against their setpoints, (b) the inputs and {second}]"
                  f"({link}/{figure.file_name})",
                  "",
                  _numbers(figure),
                  ""]
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    from bench.plot import _pyplot, _save
    from flatloops.util.io import ensure_writable

    out, page_path = args.out, args.page
    ensure_writable(out / "paper-figures.png", "--out")  # before the runs
    ensure_writable(page_path, "--page")
    figures = runs(args.controller, args.duration)
    plt = _pyplot()
    for figure in figures:
        print(f"figure: {_save(draw(figure), plt, out / figure.file_name, dpi=DPI)}")
    write_text(page_path, page(figures, out, page_path))
    print(f"page: {page_path}")
    return 0
