"""``python -m bench plot --profiles``: performance profiles of a suite's rows, one panel per
system: for each controller, the fraction of the cases (scenario, trajectory, seed) on which its
rms e13 is at most tau times flatness's, against tau (Dolan and More's profiles, as Agarwal et al.
2021 recommend beside the aggregate scores). A curve to the upper left is better; its value at
tau = 1 is the fraction of cases where it does at least as well as flatness; a run that failed
never counts, a case where flatness failed is left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.leaderboard import _error, _registry_order
from bench.plot import _pyplot, _save, colour
from flatloops.errors import InvalidParameter
from flatloops.runner.statistics import performance_profile

TAUS = np.logspace(-3, 3, 241)  #: the ratios the curves are drawn at


def profiles(rows: list[dict], baseline: str = "flatness") -> dict[str, dict[str, np.ndarray]]:
    """Per system and controller, its profile at :data:`TAUS` over the cases it shares with
    ``baseline`` (a failed run of it: an infinite ratio)."""
    by: dict[tuple[str, str], dict[tuple, dict]] = {}
    for row in rows:
        case = (row["scenario"], row["trajectory"], row["seed"], row.get("estimator"))
        by.setdefault((row["system"], row["controller"]), {})[case] = row
    out: dict[str, dict[str, np.ndarray]] = {}
    for (system, controller), mine in by.items():
        base = by.get((system, baseline), {})
        ratios = [(_error(mine[c]) or np.inf) / _error(base[c]) for c in mine
                  if c in base and _error(base[c]) is not None]
        if ratios:
            out.setdefault(system, {})[controller] = performance_profile(ratios, TAUS)
    return out


def profiles_figure(folder: Path, path: Path) -> Path:
    """The performance profiles of the rows in ``folder`` (a suite's ``--out``) into ``path``."""
    from flatloops.runner.results import RESULTS, read_results

    results = folder / RESULTS if folder.is_dir() else folder
    if not results.exists():
        raise InvalidParameter(f"--results {str(folder)!r}: no {RESULTS} there; give a suite's --out folder")
    curves = profiles(read_results(results).rows)
    if not curves:
        raise InvalidParameter(f"--results {str(folder)!r}: no cases shared with flatness to profile")
    plt = _pyplot()
    systems = sorted(curves)
    fig, axes = plt.subplots(len(systems), 1, figsize=(9, 3.0 * len(systems)), constrained_layout=True,
                             squeeze=False)
    everyone = sorted({c for mine in curves.values() for c in mine}, key=_registry_order)
    for ax, system in zip(axes[:, 0], systems, strict=True):
        for controller in sorted(curves[system], key=_registry_order):
            ax.plot(TAUS, curves[system][controller], color=colour(everyone.index(controller)), lw=1.2,
                    label=controller)
        ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
        ax.set(xscale="log", ylim=(0, 1.02), ylabel="fraction of cases", title=system)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", ncol=3, loc="lower right")
    axes[-1, 0].set_xlabel("tau: rms e13 at most tau x flatness's")
    return _save(fig, plt, path)
