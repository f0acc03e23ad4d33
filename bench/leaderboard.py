"""The suite's leaderboard: per system and scenario, each controller's figures over its runs.

Columns: the median of the steady-state RMS tracking error ``rms_e13`` over trajectories (and
seeds), its spread (interquartile range, p75 - p25), the worst ``max_e13``, the median control
effort and the failure rate (runs that diverged). For a random scenario (noise) three more
columns summarise the runs over trajectories and seeds as safe-control-gym does: the mean and
standard deviation of ``rms_e13`` and its CVaR at 0.5 (the mean of the worse half).

Rows that carry them (suites run since the robust controllers came) add the medians of
``bias_e13`` (the steady-state error a constant disturbance leaves), ``tv_u`` (the input's
total variation per second: chattering) and ``saturated`` (the fraction of inputs at a limit).

The ratio tables (:func:`ratio_table`: a controller's median over flatness's, per scenario) give
each ratio its 95 % interval, a two-stage bootstrap over the trajectories and their seeds
(:mod:`flatloops.runner.statistics`, seeded per cell), bold where it excludes 1; the score table
(:func:`score_table`) gives per system and controller the interquartile mean of flatness's error
over the controller's case by case, with its interval, the failures and the mean of the worst half.

Rows that carry the controller's compute time (:mod:`flatloops.util.compute_time`) add its median
wall time per step over the runs, with the worst run's 99th percentile, in microseconds (``*``:
amortised, the share of one vectorised call for all copies of a batch), and ``real time``:
``yes`` when every run's 99th percentile is within its control period on the machine that ran
the suite, else the fraction of runs that kept up.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict

import numpy as np

from flatloops.runner.statistics import (
    RESAMPLES,
    Interval,
    bootstrap,
    interquartile_mean,
    median_ratio,
    paired_bootstrap,
    row_error,
    seed_of,
)
from flatloops.scenarios import SCENARIOS, is_random
from flatloops.systems import SYSTEMS
from flatloops.util.compute_time import real_time
from flatloops.util.provenance import describe


def _fmt(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.3g}"


def cvar(values: np.ndarray, alpha: float = 0.5) -> float:
    """Mean of the worst ``alpha`` fraction of ``values`` (larger is worse)."""
    ordered = np.sort(values)[::-1]
    k = max(1, math.ceil(alpha * len(ordered)))
    return float(ordered[:k].mean())


_EXTRA = ("bias_e13", "tv_u", "saturated")


def median_or_div(runs: list[dict]) -> float:
    """The median ``rms_e13`` of the runs that finished with a steady part, or inf where more than
    half of ``runs`` did not (the tables' ``div``)."""
    ok = [r["metrics"]["rms_e13"] for r in runs
          if r["status"] == "ok" and r["metrics"]["rms_e13"] is not None]
    return float(np.median(ok)) if 2 * len(ok) >= len(runs) else float("inf")


def _median(rows: list[dict], key: str) -> float:
    values = [r["metrics"][key] for r in rows if r["metrics"].get(key) is not None]
    return float(np.median(values)) if values else float("nan")


def made_with(rows: list[dict]) -> str:
    """One line naming the versions that made ``rows`` (each distinct set once)."""
    made = list({json.dumps(r.get("provenance"), sort_keys=True): r.get("provenance") for r in rows}.values())
    return "Made with " + "; ".join(describe(m) for m in made) + ".\n"


def leaderboard(rows: list[dict]) -> str:
    """Markdown tables, one per (system, scenario), rows ordered by the median error, after the
    line that says what made the rows (:func:`made_with`)."""
    groups: dict[tuple[str, str, str | None], dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:  # under sensing, each estimator a table of its own
        groups[(row["system"], row["scenario"], row.get("estimator"))][row["controller"]].append(row)
    out = []
    extra = any(_EXTRA[0] in (row["metrics"] or {}) for row in rows)  # rows of a recent suite
    timed = any(row.get("compute") for row in rows)  # rows that carry compute times
    for system in sorted({key[0] for key in groups}):
        mine = [(sc, est) for (sy, sc, est) in groups if sy == system]
        order = sorted(set(mine), key=lambda k: (_scenario_order(k[0]), _estimator_order(k[1])))
        for scenario, estimator in order:
            random = is_random(scenario, system)
            head = "| controller | median rms e13 | spread (IQR) | worst max e13 | median effort | failures |"
            rule = "|---|---|---|---|---|---|"
            if extra:
                head += " median bias e13 | median TV(u)/s | saturated |"
                rule += "---|---|---|"
            if random:
                head += " mean rms e13 | std | CVaR 0.5 |"
                rule += "---|---|---|"
            if timed:
                head += " step [us] median (p99) | real time |"
                rule += "---|---|"
            table = []
            group = groups[(system, scenario, estimator)]
            for controller, runs in group.items():
                ok = [r for r in runs if r["status"] == "ok"]
                steady = [r for r in ok if r["metrics"]["rms_e13"] is not None]  # a steady part
                rms = np.array([r["metrics"]["rms_e13"] for r in steady])
                worst = max((r["metrics"]["max_e13"] for r in steady), default=float("nan"))
                effort = np.median([r["metrics"]["effort"] for r in ok]) if ok else float("nan")
                median = float(np.median(rms)) if len(rms) else float("inf")
                spread = float(np.subtract(*np.percentile(rms, [75, 25]))) if len(rms) else float("nan")
                line = (f"| {controller} | {_fmt(median)} | {_fmt(spread)} | {_fmt(worst)} | {_fmt(effort)} "
                        f"| {len(runs) - len(ok)}/{len(runs)} |")
                if extra:
                    line += "".join(f" {_fmt(_median(steady if key != 'saturated' else ok, key))} |"
                                    for key in _EXTRA)
                if random:
                    line += (f" {_fmt(float(rms.mean()) if len(rms) else float('nan'))} "
                             f"| {_fmt(float(rms.std()) if len(rms) else float('nan'))} "
                             f"| {_fmt(cvar(rms) if len(rms) else float('nan'))} |")
                if timed:
                    line += compute_cells(runs)
                table.append((median, line))
            n_traj = len({r["trajectory"] for runs in group.values() for r in runs})
            n_seed = len({r["seed"] for runs in group.values() for r in runs})
            trajs = f"{n_traj} trajectories" if n_traj > 1 else "1 trajectory"
            seeds = f" x {n_seed} seeds" if n_seed > 1 else " x 1 seed"
            shown = scenario if estimator is None else f"{scenario}, estimator {estimator}"
            out.append(f"#### {system}, {shown} ({trajs}" + (f"{seeds})" if random else ")") + "\n")
            out.append("\n".join([head, rule] + [line for _, line in sorted(table)]) + "\n")
    note = TIMING_NOTE if timed else ""
    return made_with(rows) + note + "\n" + "\n".join(out)


def _scenario_order(scenario: str) -> tuple[int, str]:
    """A (composed) scenario's place: its first part's in the registry, then by name."""
    names = list(SCENARIOS.keys())
    first = scenario.split("+")[0]
    return (names.index(first) if first in names else len(names), scenario)


def _estimator_order(estimator: str | None) -> tuple[int, str]:
    """Built-in estimators in the registry's order (truth first), then the others by name."""
    from flatloops.estimators import ESTIMATORS

    names = list(ESTIMATORS.keys())
    if estimator is None:
        return (-1, "")
    return (names.index(estimator), "") if estimator in names else (len(names), estimator)


def sensing_table(rows: list[dict], scenario: str = "sensing") -> str:
    """Markdown: per system and controller, the median ``rms_e13`` of the runs of ``scenario``
    (one with sensing) with each estimator, truth first: what each law is worth with what the
    machine measures; ``div`` where more than half diverged, blank where not run."""
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for row in rows:
        if row["scenario"] == scenario and "estimator" in row:
            groups[(row["system"], row["controller"], row["estimator"])].append(row)
    estimators = sorted({k[2] for k in groups}, key=_estimator_order)
    lines = ["| system | controller | " + " | ".join(estimators) + " |",
             "|---|---|" + "---|" * len(estimators)]
    for system in sorted({k[0] for k in groups}):
        for controller in sorted({k[1] for k in groups if k[0] == system}, key=_registry_order):
            cells = []
            for estimator in estimators:
                runs = groups.get((system, controller, estimator))
                if not runs:
                    cells.append("")
                    continue
                median = median_or_div(runs)
                cells.append(_fmt(median) if math.isfinite(median) else "div")
            lines.append(f"| {system} | {controller} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def sensing_headline(rows: list[dict], baseline: str = "flatness") -> str:
    """Markdown, one line per system: ``baseline``'s median ``rms_e13`` under ``sensing`` with
    ``truth`` and with its best built-in estimator, the same under ``sensing+real``, and the law and
    estimator that do best there (medians over trajectories and seeds; ``div``: more than half
    diverged)."""
    medians: dict[tuple[str, str, str, str], float] = {}
    groups: dict[tuple[str, str, str, str], list[dict]] = defaultdict(list)
    for row in rows:
        if "estimator" in row:
            groups[(row["system"], row["scenario"], row["controller"], row["estimator"])].append(row)
    for key, runs in groups.items():
        medians[key] = median_or_div(runs)

    def best(system: str, scenario: str, controller: str | None) -> str:
        found = [(v, k[2], k[3]) for k, v in medians.items() if k[0] == system and k[1] == scenario
                 and k[3] != "truth" and (controller is None or k[2] == controller)]
        if not found:
            return ""
        value, law, estimator = min(found)
        shown = "div" if not math.isfinite(value) else _fmt(value)
        return f"{estimator} {shown}" if controller is not None else f"{law} + {estimator} {shown}"

    def value(key) -> str:
        v = medians.get(key)
        return "" if v is None else "div" if not math.isfinite(v) else _fmt(v)

    lines = [f"| system | {baseline}, truth | {baseline}, best estimator | {baseline}, sensing+real, best "
             "estimator | best under sensing+real |", "|---|---|---|---|---|"]
    for system in sorted({k[0] for k in groups}, key=lambda s: list(SYSTEMS.keys()).index(s)):
        lines.append(f"| {system} | {value((system, 'sensing', baseline, 'truth'))} | "
                     f"{best(system, 'sensing', baseline)} | {best(system, 'sensing+real', baseline)} | "
                     f"{best(system, 'sensing+real', None)} |")
    return "\n".join(lines) + "\n"


def estimation_table(rows: list[dict]) -> str:
    """Markdown: per system, scenario with sensing and estimator, the median estimation error
    (``est_rms_e13``, ``est_rms_e46``) over every law's runs that reached a steady part, and how
    many of those runs the medians are of."""
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for row in rows:
        if "estimator" in row and row["estimator"] != "truth" and row["metrics"] is not None:
            groups[(row["system"], row["scenario"], row["estimator"])].append(row)
    lines = ["| system | scenario | estimator | median est rms e13 | median est rms e46 | runs |",
             "|---|---|---|---|---|---|"]
    for key in sorted(groups, key=lambda k: (k[0], _scenario_order(k[1]), _estimator_order(k[2]))):
        runs = [r for r in groups[key] if r["metrics"].get("est_rms_e13") is not None]
        cells = [_fmt(_median(runs, name)) for name in ("est_rms_e13", "est_rms_e46")]
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {cells[0]} | {cells[1]} | {len(runs)} |")
    return "\n".join(lines) + "\n"


#: what the compute columns mean, under the "Made with" line of a leaderboard that has them
TIMING_NOTE = ("Step: the controller's wall time per control step on the machine that ran the suite "
               "(median over runs, worst run's p99 in brackets; * amortised: a vectorised law's share of "
               "one call for all copies of a batch, less than a single run's step); real time: every run's "
               "p99 within its control period.\n")


def _kept_up(computes: list[dict]) -> str:
    """``yes`` when every run's p99 step is within its period (:func:`real_time`), ``no`` when
    none is, else the fraction that are."""
    kept = [real_time(c) for c in computes]
    return "yes" if all(kept) else "no" if not any(kept) else f"{sum(kept)}/{len(kept)}"


def compute_cells(runs: list[dict]) -> str:
    """The two compute-time cells of a leaderboard line (module docstring)."""
    computes = [r["compute"] for r in runs
                if r.get("compute") and r["compute"].get("wall_median") is not None]
    if not computes:
        return " n/a | n/a |"
    median = float(np.median([c["wall_median"] for c in computes])) * 1e6
    worst = max(c["wall_p99"] for c in computes) * 1e6
    mark = "*" if any(c.get("amortised") for c in computes) else ""
    feasible = _kept_up(computes)
    return f" {median:.3g}{mark} ({worst:.3g}) | {feasible} |"


#: The scenarios of the ratio table, in its column order.
RATIO_SCENARIOS = ("nominal", "mismatch", "disturbance", "bias", "noise", "saturation", "slow", "failure",
                   "friction", "actuators", "real")


def _registry_order(controller: str) -> tuple[int, str]:
    """Built-ins in the registry's order, then the others by name (not the rows' order, which a
    batched suite changes)."""
    from flatloops.controllers import CONTROLLERS

    names = list(CONTROLLERS.keys())
    return (names.index(controller), "") if controller in names else (len(names), controller)


def ratio_table(rows: list[dict], baseline: str = "flatness") -> str:
    """Markdown: per system and controller, the median ``rms_e13`` over the scenario's runs
    divided by ``baseline``'s (below 1: better than it), per scenario; ``div`` where the
    controller diverged in more than half of the runs, blank where the scenario was not run."""
    medians: dict[tuple[str, str, str], float] = {}
    groups: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for row in rows:
        groups[(row["system"], row["controller"], row["scenario"])].append(row)
    for key, runs in groups.items():
        medians[key] = median_or_div(runs)
    scenarios = [s for s in RATIO_SCENARIOS if any(k[2] == s for k in groups)]
    lines = ["| system | controller | " + " | ".join(scenarios) + " |", "|---|---|" + "---|" * len(scenarios)]
    for system in sorted({k[0] for k in groups}):
        controllers = sorted({k[1] for k in groups if k[0] == system and k[1] != baseline},
                             key=_registry_order)
        for controller in controllers:
            cells = []
            for scenario in scenarios:
                mine = medians.get((system, controller, scenario))
                base = medians.get((system, baseline, scenario))
                if mine is None or base is None:
                    cells.append("")
                elif not math.isfinite(mine):
                    cells.append("div")
                elif not math.isfinite(base):
                    cells.append("ok / div")
                else:
                    key = (system, controller, scenario)
                    interval = ratio_interval(groups[key], groups[(system, baseline, scenario)], key)
                    cells.append(_interval_cell(mine / base, interval))
            lines.append(f"| {system} | {controller} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n" + (f"\n{INTERVAL_NOTE}\n" if scenarios else "")


#: what a ratio cell's interval means, under a table that has them
INTERVAL_NOTE = (f"In brackets: the 95 % interval of the ratio, a two-stage bootstrap over the trajectories "
                 f"and their seeds ({RESAMPLES} resamples, seeded per cell: reproducible to the bit; "
                 "flatloops.runner.statistics); **bold**: the interval excludes 1, the evidence says the "
                 "controller differs from the baseline.")


def _interval_cell(ratio: float, interval: Interval | None) -> str:
    """``0.797 [0.71, 0.88]``, bold where the interval excludes 1."""
    if interval is None or not math.isfinite(interval.low):
        return f"{ratio:.3g}"
    text = f"{ratio:.3g} [{_bound(interval.low)}, {_bound(interval.high)}]"
    return f"**{text}**" if interval.excludes(1.0) else text


def _bound(x: float) -> str:
    """An interval's bound, to three digits, or near 1 to as many as show it is not 1 (1.003,
    0.99996: three would print 1 and hide that the interval excludes it)."""
    if abs(x - 1.0) < 1e-9:  # 1 to round-off (a law that equals the baseline)
        return "1"
    if abs(x - 1.0) >= 0.005:
        return f"{x:.3g}"
    return f"{x:.{max(4, math.ceil(-math.log10(abs(x - 1.0))) + 1)}g}"


def ratio_interval(mine: list[dict], base: list[dict], key: tuple) -> Interval | None:
    """The two-stage bootstrap interval of the ratio of medians of ``mine`` over ``base`` (rows of
    one system and scenario), paired by trajectory and seed (a run that failed, or has no steady
    part, left out as the medians leave it); None when they share no case."""
    def errors(runs: list[dict]) -> dict[tuple, float]:
        return {(r["trajectory"], r["seed"], r.get("estimator")): row_error(r) for r in runs}

    a, b = errors(mine), errors(base)
    shared = sorted(set(a) & set(b), key=lambda c: (c[0], c[1], str(c[2])))
    if not shared:
        return None
    trajectories = sorted({c[0] for c in shared})
    group_a = [[a[c] for c in shared if c[0] == t] for t in trajectories]
    group_b = [[b[c] for c in shared if c[0] == t] for t in trajectories]
    return paired_bootstrap(group_a, group_b, median_ratio, seed=seed_of(*key))


#: the statuses a score counts as failures (the run did not finish its reference)
FAILED = ("diverged", "failed", "timeout", "error", "crashed", "stopped", "interrupted")


def score_table(rows: list[dict], baseline: str = "flatness") -> str:
    """Markdown: per system and controller, over every case it shares with ``baseline`` (all
    scenarios, trajectories and seeds of the rows): the **score**, the interquartile mean of the
    per-case ratio baseline's rms e13 / the controller's (higher is better; 1: as the baseline; a
    run of the controller that failed scores 0; cases where the baseline failed left out), with its
    two-stage bootstrap interval over the trajectories; the **failure rate** (runs that diverged,
    failed, timed out, errored, crashed or were stopped); the **worst half**, the mean of the worst
    half of the per-case ratios the other way up (controller / baseline, safe-control-gym's
    worst-case mean; ``inf`` where a failure is among them)."""
    by: dict[tuple[str, str], dict[tuple, dict]] = defaultdict(dict)
    for row in rows:
        case = (row["scenario"], row["trajectory"], row["seed"], row.get("estimator"))
        by[(row["system"], row["controller"])][case] = row
    lines = ["| system | controller | score (IQM of baseline / it) | failures | worst half (it / baseline) |",
             "|---|---|---|---|---|"]
    for system in sorted({k[0] for k in by}):
        base = by.get((system, baseline), {})
        for controller in sorted({k[1] for k in by if k[0] == system}, key=_registry_order):
            mine = by[(system, controller)]
            failed = sum(r["status"] in FAILED for r in mine.values())
            shared = sorted((c for c in mine if c in base and _error(base[c]) is not None), key=str)
            if not shared:
                lines.append(f"| {system} | {controller} |  | {failed}/{len(mine)} |  |")
                continue
            scores = {c: (_error(base[c]) / _error(mine[c]) if _error(mine[c]) else 0.0) for c in shared}
            trajectories = sorted({c[1] for c in shared})
            groups = [[scores[c] for c in shared if c[1] == t] for t in trajectories]
            interval = bootstrap(groups, interquartile_mean, seed=seed_of(system, controller, "score"))
            worse = np.sort([1.0 / v if v > 0 else np.inf for v in scores.values()])[::-1]
            worst = float(worse[: max(1, math.ceil(len(worse) / 2))].mean())
            cell = f"{_fmt(interval.value)} [{_bound(interval.low)}, {_bound(interval.high)}]"
            shown = "inf" if worst == np.inf else _fmt(worst)
            lines.append(f"| {system} | {controller} | {cell} | {failed}/{len(mine)} | {shown} |")
    return "\n".join(lines) + "\n"


def _error(row: dict) -> float | None:
    """A row's rms e13 where the run finished with a steady part, else None (0 counts: a
    baseline of 0 has no ratio)."""
    value = row_error(row)
    return None if math.isnan(value) or value == 0 else value


def compute_table(rows: list[dict]) -> str:
    """Markdown: per system and controller (over every scenario at one control rate), what a
    control step cost on the machine that ran the rows: the median over runs of the median
    wall time per step, the worst run's p99 and maximum, the median first step (a planner's
    cold start), the median fraction of steps over the control period, solver iterations per
    solve where reported, and whether every run kept up (:func:`real_time`). Empty when no row
    carries compute times."""
    groups: dict[tuple, list[dict]] = defaultdict(list)
    for row in rows:
        compute = row.get("compute")
        if compute and compute.get("wall_median") is not None:
            groups[(row["system"], row["controller"], compute["period"])].append(compute)
    if not groups:
        return ""
    lines = ["| system | controller | rate [Hz] | runs | step median [us] | worst p99 [us] | worst max [us] "
             "| first step [us] | over the period | solver iterations | real time |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (system, controller, period), computes in sorted(
            groups.items(), key=lambda item: (item[0][0], _registry_order(item[0][1]), -item[0][2])):
        def us(key, f, computes=computes):
            return f([c[key] for c in computes]) * 1e6
        mark = "*" if any(c.get("amortised") for c in computes) else ""
        solved = [c["solver"] for c in computes if c.get("solver")]
        iterations = ""
        if solved:
            total = sum(s["iterations_total"] for s in solved)
            solves = sum(sum(s["status"].values()) for s in solved)
            iterations = f"{total / solves:.3g} per solve" if solves else ""
        feasible = _kept_up(computes)
        lines.append(f"| {system} | {controller} | {1 / period:g} | {len(computes)} "
                     f"| {us('wall_median', np.median):.3g}{mark} | {us('wall_p99', max):.3g} "
                     f"| {us('wall_max', max):.3g} | {us('first_wall', np.median):.3g} "
                     f"| {100 * float(np.median([c['over_period'] for c in computes])):.2g} % "
                     f"| {iterations} | {feasible} |")
    return "\n".join(lines) + "\n"


HEADLINE_SCENARIOS = ("nominal", "mismatch", "noise", "disturbance", "real")
#: the scenarios whose best controller the headline names
HEADLINE_BEST = ("mismatch", "real")


def headline_table(rows: list[dict], baseline: str = "flatness") -> str:
    """Markdown, the README's headline table: per system, ``baseline``'s median ``rms_e13`` (rad for
    the arms, m and rad for the vehicles) in each of :data:`HEADLINE_SCENARIOS` (``div`` where
    more than half of its runs diverged), and under ``mismatch`` the controller with the lowest
    median, and the same under ``real`` (:data:`HEADLINE_BEST`), over all the rows' trajectories
    and seeds."""
    runs: dict[tuple[str, str, str], list[dict]] = defaultdict(list)
    for row in rows:
        runs[(row["system"], row["controller"], row["scenario"])].append(row)
    medians = {}
    for key, group in runs.items():
        medians[key] = median_or_div(group)
    order = list(SYSTEMS)
    systems = sorted({row["system"] for row in rows},
                     key=lambda s: (order.index(s) if s in order else len(order), s))
    head = " | ".join(f"{baseline}, {s}" for s in HEADLINE_SCENARIOS)
    best_head = " | ".join(f"best under {s}" for s in HEADLINE_BEST)
    lines = [f"| system | {head} | {best_head} |",
             "|---|" + "---|" * (len(HEADLINE_SCENARIOS) + len(HEADLINE_BEST))]
    for system in systems:
        cells = []
        for scenario in HEADLINE_SCENARIOS:
            value = medians.get((system, baseline, scenario))
            cells.append("" if value is None else "div" if not math.isfinite(value) else _fmt(value))
        for scenario in HEADLINE_BEST:
            rivals = {c: v for (s, c, sc), v in medians.items()
                      if s == system and sc == scenario and math.isfinite(v)}
            best = min(rivals, key=lambda c: (rivals[c], c)) if rivals else None
            cells.append(f"{best} {_fmt(rivals[best])}" if best else "")
        lines.append(f"| {system} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
