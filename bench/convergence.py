"""``python -m bench convergence``: how far each system's plant step is from convergence.

For every trajectory of each system it runs the nominal flatness case at the system's physics
step h (:attr:`~flatloops.systems.System.physics_dt`), at h/2 and at h/4, and prints a Markdown
table of ``rms_e13`` with the relative change from h to h/2 and from h/2 to h/4 (relative to
the finer value, or to :data:`ROUND_OFF` where the error is round-off). A system's
default is converged when halving it moves ``rms_e13`` by less than :data:`TOLERANCE` on every
trajectory; ``--check`` exits 1 where one does not. The documentation's Physics step table
(docs/metrics.md) is this command's output.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from flatloops.runner.case import run_case
from flatloops.systems import SYSTEMS

#: the largest relative change of rms_e13 that halving the default step may make
TOLERANCE = 0.01
#: errors below this [rad or m] are round-off (a regulation trajectory's 1e-14): a change is
#: relative to the larger of the finer step's error and this floor
ROUND_OFF = 1e-9
#: the steps, as fractions of the default
FRACTIONS = (1.0, 0.5, 0.25)


def rms_at(system: str, trajectory: int, physics_dt: float) -> float:
    """Flatness's nominal ``rms_e13`` on ``trajectory`` with physics steps of at most
    ``physics_dt`` [s]."""
    return run_case(system, trajectory, physics_dt=physics_dt).metrics.rms_e13


def _task(task: tuple[str, int, float]) -> float:
    return rms_at(*task)


def change(coarse: float, fine: float) -> float:
    """The relative change of ``rms_e13`` from a step to half of it (relative to the finer
    step's value, or to :data:`ROUND_OFF` where that is smaller)."""
    return abs(coarse - fine) / max(abs(fine), ROUND_OFF)


def measure(systems, trajectories=None, jobs: int = 2) -> dict[tuple[str, int], list[float]]:
    """``{(system, trajectory): [rms_e13 at h, h/2, h/4]}``."""
    tasks = []
    for name in systems:
        system = SYSTEMS.get(name)
        for number in trajectories or system.trajectories.keys():
            tasks += [(name, number, system.physics_dt * f) for f in FRACTIONS]
    with ProcessPoolExecutor(jobs) as pool:
        values = list(pool.map(_task, tasks))
    out: dict[tuple[str, int], list[float]] = {}
    for (name, number, _), value in zip(tasks, values, strict=True):
        out.setdefault((name, number), []).append(value)
    return out


def markdown(results: dict[tuple[str, int], list[float]]) -> str:
    """The table of :func:`measure`'s results."""
    lines = ["| system | step h [ms] | traj | rms e13 at h | at h/2 | at h/4 | change h -> h/2 "
             "| h/2 -> h/4 |",
             "|---|---|---|---|---|---|---|---|"]
    for (name, number), (full, half, quarter) in results.items():
        step = SYSTEMS.get(name).physics_dt * 1e3
        lines.append(f"| {name} | {step:g} | {number} | {full:.6g} | {half:.6g} | {quarter:.6g} "
                     f"| {100 * change(full, half):.2g} % | {100 * change(half, quarter):.2g} % |")
    return "\n".join(lines) + "\n"


def main(args: argparse.Namespace) -> int:
    results = measure(args.systems, args.trajs, args.jobs)
    print(markdown(results), end="")
    worst = {}
    for (name, _), (full, half, _) in results.items():
        worst[name] = max(worst.get(name, 0.0), change(full, half))
    failed = [name for name, value in worst.items() if value >= TOLERANCE]
    for name, value in worst.items():
        print(f"{name}: halving its {SYSTEMS.get(name).physics_dt * 1e3:g} ms step moves rms_e13 by at most "
              f"{100 * value:.2g} %" + (" (not converged)" if name in failed else ""))
    return 1 if args.check and failed else 0
