"""``python -m bench table``: the nominal metrics of every trajectory as a Markdown table.

The documentation's tables (docs/systems/) are this command's output (a test holds them equal).
"""

from __future__ import annotations

import argparse

from flatloops.runner.case import run_case
from flatloops.runner.metrics import Metrics
from flatloops.systems import SYSTEMS


def _cell(value) -> str:
    return "n/a" if value is None else f"{value:.3g}"


def _yes_no(value) -> str:
    return "n/a" if value is None else "yes" if value else "no"


def markdown_table(system_name: str, metrics: dict[int, Metrics] | None = None) -> str:
    """The table for ``system_name``; ``metrics`` by trajectory number, or run them here."""
    system = SYSTEMS.get(system_name)
    unit13, unit46 = system.e13_unit, system.e46_unit
    units = [label[label.index("[") + 1 : -1] for label in system.u_labels]
    unit_u = f"[{units[0]}]" if len(set(units)) == 1 else f"[{' / '.join(units)}]"
    lines = [
        f"| traj | rms e13 {unit13} | max e13 {unit13} | rms e46 {unit46} | settling [s] "
        f"| peak abs(u) {unit_u} | effort {system.effort_unit} | V monotone |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for number in system.trajectories:
        m = metrics[number] if metrics is not None else run_case(system, number).metrics
        peaks = " / ".join(_cell(p) for p in m.peak_u) if m.peak_u is not None else "n/a"
        settling = "never settled" if m.settled is False else _cell(m.settling_time)
        lines.append(
            f"| {number} | {_cell(m.rms_e13)} | {_cell(m.max_e13)} | {_cell(m.rms_e46)} | {settling} "
            f"| {peaks} | {_cell(m.effort)} | {_yes_no(m.V_monotone)} |"
        )
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    print("\n\n".join(markdown_table(name) for name in args.systems))
    return 0
