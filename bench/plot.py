"""``python -m bench plot``: the tracking error of the four controllers, one trajectory per
system, nominal and disturbed, as a PNG (needs the optional extra ``flatloops[plot]``,
i.e. matplotlib)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from flatloops.case import run_case
from flatloops.controllers import CONTROLLERS, resolve
from flatloops.errors import InvalidParameter
from flatloops.interrupts import deferred_interrupt
from flatloops.io import ensure_writable, temporary_path

PANELS = [("arm", 3, "nominal"), ("arm", 3, "mismatch"), ("auv", 3, "nominal"), ("auv", 3, "disturbance")]
COLORS = {"flatness": "#1f77b4", "backstepping": "#ff7f0e", "ctc": "#2ca02c", "pd": "#d62728"}
STYLES = {"flatness": "-", "backstepping": "--", "ctc": ":", "pd": "-"}


def plot(path: Path) -> Path:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InvalidParameter(
            "python -m bench plot needs matplotlib: pip install 'flatloops[plot]'") from None
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    for ax, (system, traj, scenario) in zip(axes.flat, PANELS, strict=True):
        for controller in [c for c in CONTROLLERS.keys() if resolve(c).supports(system)]:
            run = run_case(system, traj, controller=controller, scenarios=(scenario,)).run
            stride = max(1, len(run.t) // 2000)
            ax.semilogy(run.t[::stride], np.abs(run.e13[::stride]).max(axis=1), STYLES[controller],
                        color=COLORS[controller], label=controller, lw=1.4)
        unit = "rad" if system == "arm" else "m, rad"
        ax.set(title=f"{system}, trajectory {traj}, {scenario}", xlabel="t [s]",
               ylabel=f"max |e13| [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
    axes.flat[0].legend(loc="lower left")
    fig.suptitle("Tracking error of the four controllers (MuJoCo in the loop, 1 kHz; "
                 "flatness, backstepping and ctc overlap on the arm: the same law)")
    tmp = temporary_path(path)
    with deferred_interrupt():
        try:
            fig.savefig(tmp, dpi=110, format="png")
            tmp.replace(path)
        finally:
            plt.close(fig)
            tmp.unlink(missing_ok=True)
    return path


def main(args: argparse.Namespace) -> int:
    ensure_writable(args.out, "--out")  # before the 20 s of runs
    print(f"figure: {plot(args.out)}")
    return 0
