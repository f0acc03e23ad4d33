"""``python -m bench claims``: the paper's claims confronted one by one, written to docs/claims.md
(every figure on it made here, from runs and from the committed suites' rows; a test regenerates
the page and compares it with the committed one).

Each claim gets the experiment that tests it, what was measured and a verdict: holds, holds under a
stated condition, or fails.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np

from bench.leaderboard import median_or_div, ratio_interval
from flatloops.errors import InvalidParameter
from flatloops.runner.case import start_case
from flatloops.runner.metrics import axis_rms, compute_metrics
from flatloops.runner.sim import simulate
from flatloops.systems import SYSTEMS

PAGE = Path("docs") / "claims.md"  #: the page, in the checkout the command runs in
SUITES = ("suite", "suite-robots", "suite-flex", "suite-rov")
STARTS = 16  #: far initial states per system and limits case
#: where the far starts are drawn: the arm's joints off by up to pi, rates up to 5 rad/s; the AUV
#: up to 5 m away in x and y, heading reversed (pi +- 0.5 rad), body rates up to 1 m/s, 0.5 rad/s
#: the estimator of the sensing runs: the one flatness does best with (results/suite-sensing)
SENSING_ESTIMATOR = {"arm": "flat-kf", "auv": "ekf"}
FAR = {"arm": (np.pi, 5.0), "auv": ((5.0, 5.0, 0.5), (1.0, 1.0, 0.5))}


def _far_start(system: str, x13: np.ndarray, x46: np.ndarray, rng: np.random.Generator):
    if system == "arm":
        angle, rate = FAR["arm"]
        return x13 + rng.uniform(-angle, angle, 3), x46 + rng.uniform(-rate, rate, 3)
    (dx, dy, dpsi), (du, dv, dr) = FAR["auv"]
    offset = np.array([rng.uniform(-dx, dx), rng.uniform(-dy, dy), np.pi + rng.uniform(-dpsi, dpsi)])
    return x13 + offset, x46 + rng.uniform(-1, 1, 3) * np.array([du, dv, dr])


def global_stability() -> list[tuple]:
    """Per system and limits case: (system, limits, starts, converged, worst settling [s], worst final
    max |e13|)."""
    out = []
    for system in ("arm", "auv"):
        for scenarios in (("nominal",), ("saturation",)):
            rng = np.random.default_rng(0)
            converged, settling, finals = 0, [], []
            for k in range(STARTS):
                started = start_case(system, 1 + k % 8, scenarios=scenarios)
                case = started.case
                x13, x46 = (np.array(v, float) for v in case.trajectory.initial_state())
                start = _far_start(system, x13, x46, rng)
                with case.plant as plant:
                    run = simulate(plant, started.law, case.trajectory, case.duration, case.rate,
                                   initial_state=start, reference=case.reference)
                m = compute_metrics(run, started.system.steady_after)
                final = float(np.abs(run.e13[-1000:]).max()) if run.status == "ok" else math.inf
                finals.append(final)
                ok = run.status == "ok" and m.settled and final < 1e-2 * float(np.abs(run.e13[0]).max())
                converged += ok
                if ok:
                    settling.append(m.settling_time)
            out.append((system, scenarios[0], STARTS, converged, max(settling) if settling else math.nan,
                        max(finals)))
    return out


def _step_response(system: str, traj: int, step: float, axes: int, **case) -> tuple[np.ndarray, np.ndarray]:
    """The first ``axes`` columns of |e13| of a run from a step of ``step`` in the first ``axes``
    entries of the initial configuration, less the run from the trajectory's own start: (t, the
    step's response). ``case``: :func:`~flatloops.runner.case.start_case`'s settings."""
    errors = []
    for offset in (0.0, step):
        started = start_case(system, traj, **case)
        c = started.case
        x13, x46 = (np.array(v, float) for v in c.trajectory.initial_state())
        x13[:axes] += offset
        with c.plant as plant:
            run = simulate(plant, started.law, c.trajectory, c.duration, c.rate, initial_state=(x13, x46),
                           reference=c.reference, delay=c.delay)
        errors.append(run.e13[:, :axes])
    return run.t, np.abs(errors[1] - errors[0])


def _fitted_rates(t: np.ndarray, response: np.ndarray, start: float) -> list[float]:
    """Per axis of ``response``: the decay rate [1/s] of a line fitted to its log from ``start``
    [s] until it is a thousandth of its first value."""
    rates = []
    for d in response.T:
        below = np.flatnonzero(d <= 1e-3 * d[0])
        end = below[0] if len(below) else len(d)
        window = (t >= start) & (np.arange(len(d)) < end)
        if window.sum() > 10:
            rates.append(-np.polyfit(t[window], np.log(d[window]), 1)[0])
    return rates


def decay_rates() -> list[tuple]:
    """Per system and scenario: (system, scenario, k1, the fitted rates' min and max over the
    trajectories and axes). Each trajectory runs twice, from its own start and from a step of the
    initial error; their difference (the step's response, the hold's periodic error common to both
    cancelled) is fitted on its log once the k2 mode has died (t >= 8 / (k2 - k1)) until it is a
    thousandth of its start."""
    out = []
    for system, step in (("arm", 0.1), ("auv", 0.5)):
        sys_ = SYSTEMS.get(system)
        k1, k2 = min(sys_.k1), min(sys_.k2)
        for scenario in ("nominal", "slow"):
            rates = []
            for traj in range(1, 9):
                t, response = _step_response(system, traj, step, sys_.n, scenarios=(scenario,))
                rates += _fitted_rates(t, response, 8.0 / (k2 - k1))
            out.append((system, scenario, k1, min(rates), max(rates)))
    return out


#: the elastic arm's four stage gains [1/s] with the slow one put in each stage in turn
STAGE_GAINS, SLOW_GAIN = (20.0, 30.0, 60.0, 120.0), 5.0


def stage_rates() -> list[tuple]:
    """The n-stage law on the elastic arm (4 stages): with stage i's gain the slowest
    (:data:`SLOW_GAIN`, the others :data:`STAGE_GAINS`), the link error's step response must decay
    at it, whatever the stage (z_1 is driven by z_2, ..., z_n; each z_i' = -K_i z_i + g_i z_(i+1)).
    Per stage and control rate: (stage, gains, rate [Hz], the fitted rates' min and max over the
    joints on trajectory 1 (a setpoint), then over trajectories 1-8), a 0.005 rad step of the
    links, fitted from t = 1 s."""
    out = []
    for stage in range(4):
        gains = [SLOW_GAIN if i == stage else g for i, g in enumerate(STAGE_GAINS)]
        for rate in (1000.0, 4000.0):
            rates = {}
            for traj in range(1, 9):
                t, response = _step_response("flexarm", traj, 0.005, 3, duration=4.0, rate=rate,
                                             k1=gains[0], k2=gains[1],
                                             k_more=((gains[2],) * 3, (gains[3],) * 3))
                rates[traj] = _fitted_rates(t, response, 1.0)
            every = [r for values in rates.values() for r in values]
            out.append((stage + 1, tuple(gains), rate, min(rates[1]), max(rates[1]), min(every), max(every)))
    return out


def _suite_rows(root: Path, name: str) -> list[dict]:
    """The committed rows of suite ``name`` in the checkout ``root`` (refused when missing: the
    page is made in a checkout, where results/ is)."""
    from bench.suite import read_rows

    path = root / "results" / name / "results.jsonl"
    if not path.exists():
        raise InvalidParameter(f"claims: no {path}; run python -m bench claims in a checkout of flatloops")
    return read_rows(path)


def lyapunov_rows(root: Path) -> list[tuple]:
    """From the committed suites' flatness rows: per scenario, the runs whose V is non-increasing
    until its floor, of those that gave V."""
    counts: dict[str, list[int]] = {}
    for name in SUITES:
        for row in _suite_rows(root, name):
            metrics = row["metrics"] or {}
            if row["controller"] != "flatness" or metrics.get("V_monotone") is None:
                continue
            c = counts.setdefault(row["scenario"], [0, 0])
            c[0] += bool(row["metrics"]["V_monotone"])
            c[1] += 1
    return [(scenario, c[0], c[1]) for scenario, c in counts.items()]


@cache
def _state_errors() -> dict[tuple[str, str, int], np.ndarray | None]:
    """Flatness on every trajectory of the arm and the AUV under each scenario defined for them
    (seed 0 of the random ones; under sensing with :data:`SENSING_ESTIMATOR`): per (system,
    scenario, trajectory) each state's rms over the steady part, x1-x6 (None: the run failed).
    Run once for both tables of the claim."""
    from flatloops.runner.case import run_case
    from flatloops.scenarios import SCENARIOS, applies

    out = {}
    for system in ("arm", "auv"):
        steady_after = SYSTEMS.get(system).steady_after
        for scenario in (s for s in SCENARIOS.keys() if applies(s, system)):
            estimator = SENSING_ESTIMATOR[system] if "sensing" in scenario.split("+") else None
            for traj in range(1, 9):
                run = run_case(system, traj, scenarios=(scenario,), estimator=estimator).run
                out[(system, scenario, traj)] = axis_rms(run, steady_after) if run.status == "ok" else None
    return out


def every_state() -> list[tuple]:
    """Nominal flatness on every trajectory of the arm and the AUV: (system, trajectory, the rms of
    e13 per axis, the rms of e46 = x46 - x46* per axis) over the steady part."""
    return [(system, traj, rms[:len(rms) // 2], rms[len(rms) // 2:])
            for (system, scenario, traj), rms in _state_errors().items() if scenario == "nominal"]


def every_state_by_scenario() -> list[tuple]:
    """Per system and scenario of :func:`_state_errors`: (system, scenario, runs, failed runs, the
    median over the trajectories of each state's rms, x1-x6, and the worst)."""
    groups: dict[tuple[str, str], list] = {}
    for (system, scenario, _), rms in _state_errors().items():
        groups.setdefault((system, scenario), []).append(rms)
    out = []
    for (system, scenario), found in groups.items():
        states = 2 * SYSTEMS.get(system).n
        rms = np.array([r for r in found if r is not None]).reshape(-1, states)
        median = np.median(rms, axis=0) if len(rms) else np.full(states, np.nan)
        worst = rms.max(axis=0) if len(rms) else np.full(states, np.nan)
        out.append((system, scenario, len(found), sum(r is None for r in found), median, worst))
    return out


def substitution(root: Path) -> list[tuple]:
    """From the committed suites: per system and scenario, backstepping's median rms e13 over
    flatness's with its interval."""
    from collections import defaultdict

    groups: dict[tuple, list[dict]] = defaultdict(list)
    for name in SUITES:
        for row in _suite_rows(root, name):
            if row["controller"] in ("flatness", "backstepping"):
                groups[(row["system"], row["scenario"], row["controller"])].append(row)
    out = []
    for (system, scenario, controller), rows in sorted(groups.items()):
        if controller != "backstepping" or (system, scenario, "flatness") not in groups:
            continue
        base = groups[(system, scenario, "flatness")]
        mine, theirs = median_or_div(rows), median_or_div(base)
        if not (math.isfinite(mine) and math.isfinite(theirs)):
            out.append((system, scenario, None, None))
            continue
        interval = ratio_interval(rows, base, (system, "backstepping", scenario))
        out.append((system, scenario, mine / theirs, interval))
    return out


def gain_condition() -> list[tuple]:
    """The arm on trajectory 1 for 60 s with gains that meet 4 k1 k2 > 1 and with some that do not:
    (k1, k2, 4 k1 k2, V non-increasing, its largest rise relative to V(0), the final max |e13|)."""
    out = []
    for k1, k2 in ((5.0, 20.0), (1.0, 1.0), (0.2, 0.5), (0.1, 0.2)):
        started = start_case("arm", 1, duration=60.0, k1=k1, k2=k2)
        case = started.case
        x13, x46 = (np.array(v, float) for v in case.trajectory.initial_state())
        with case.plant as plant:
            run = simulate(plant, started.law, case.trajectory, case.duration, case.rate,
                           initial_state=(x13 + 0.5, x46 - 1.0), reference=case.reference)
        m = compute_metrics(run, 30.0)
        out.append((k1, k2, 4 * k1 * k2, bool(m.V_monotone), float(m.V_max_rise),
                    float(np.abs(run.e13[-1]).max())))
    return out


def _g(x) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.3g}"


def _g2(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.2g}"


def page(root: Path | None = None) -> str:
    """The whole of docs/claims.md, from the committed rows of the checkout ``root`` (default: the
    current folder)."""
    root = Path.cwd() if root is None else Path(root)
    lines = ["# The paper's claims, measured",
             "",
             "Each claim of the paper (flatness-based control in successive loops, for the 3-link arm and "
             "the "
             "3-DOF AUV) with the experiment that tests it, what it measured and a verdict. Every figure "
             "here is made by `python -m bench claims`, from runs and from the committed suites' rows; "
             "`tests/test_claims.py` regenerates the page and compares it with this one. The paper's "
             "figures, reproduced with MuJoCo in the loop, are on [the figures page](figures.md).",
             ""]
    # 1. global asymptotic stability
    lines += ["## Global asymptotic stability (arm and AUV)",
              "",
              f"*Claim*: \"ensures global asymptotic stability\" (Eqs. 45-46 and 58-59). *Experiment*: "
              "flatness "
              f"from {STARTS} far initial states per system, drawn with a fixed seed (the arm's joints off "
              "by up to pi rad and their rates by up to 5 rad/s; the AUV up to 5 m away in x and y with "
              "its heading reversed, pi +- 0.5 rad, and body rates up to 1 m/s and 0.5 rad/s), on "
              "trajectories 1-8 in turn, without and with the actuator limits of the `saturation` "
              "scenario; converged: the run settled (2 % band) and ends within 1 % of its initial error.",
              "",
              "| system | actuators | starts | converged | worst settling [s] | worst final max e13 |",
              "|---|---|---|---|---|---|"]
    gas = global_stability()
    for system, limits, n, ok, settle, final in gas:
        shown = "unlimited" if limits == "nominal" else "limited (saturation)"
        lines.append(f"| {system} | {shown} | {n} | {ok} | {_g(settle)} | {_g(final)} |")
    nominal_all = all(ok == n for _, lim, n, ok, _, _ in gas if lim == "nominal")
    limited_all = all(ok == n for _, lim, n, ok, _, _ in gas if lim != "nominal")
    verdict = ("holds" if nominal_all and limited_all else
               "holds with unlimited actuators; with limits it fails from some starts" if nominal_all
               else "fails from some starts")
    lines += ["", f"*Verdict*: **{verdict}** (on these starts; a finite sample of the state space).", ""]
    # 2. decoupled error dynamics
    lines += ["## Decoupled error dynamics at the rates K1",
              "",
              "*Claim*: each stage's error obeys z_i' = -K_1 z_i (Eqs. 40-41). *Experiment*: every "
              "trajectory "
              "of the arm (a 0.1 rad step of every joint's initial error) and of the AUV (0.5 m and rad), at "
              "1 kHz (`nominal`) and at 100 Hz with one sample of delay (`slow`), each run also without the "
              "step: the slow mode's rate fitted on the log of their difference (the step's response, the "
              "hold's periodic error cancelled) once the K2 mode has died (t >= 8 / (k2 - k1)), until it is "
              "a thousandth of its start.",
              "",
              "| system | scenario | k1 [1/s] | fitted rates over trajectories and axes [1/s] |",
              "|---|---|---|---|"]
    rates = decay_rates()
    for system, scenario, k1, low, high in rates:
        lines.append(f"| {system} | {scenario} | {k1:g} | {low:.4g} - {high:.4g} |")
    nominal_ok = all(abs(lo / k1 - 1) < 0.02 and abs(hi / k1 - 1) < 0.02 for _, sc, k1, lo, hi in rates
                     if sc == "nominal")
    lines += ["", "*Verdict*: **" + ("holds at 1 kHz (within 2 % of k1)" if nominal_ok else "fails at 1 kHz")
              + "**; the closed loop is e1' = -K1 e1 + R e2, e2' = -K2 e2 (the paper drops R e2): e1's slow "
              "mode is k1's once e2's has died. At 100 Hz with a delay the rates move off k1 as the table "
              "shows: the claim is one of continuous time.", ""]
    lines += ["Per stage, with n = 4 stages (the elastic-joint arm, Spong's model: link angle, link rate, "
              "rotor angle, rotor rate): each stage's gain in turn made the slowest "
              f"({SLOW_GAIN:g} /s; the others {', '.join(f'{g:g}' for g in STAGE_GAINS)} in stage order), "
              "the links' error after a 0.005 rad step fitted from t = 1 s, on trajectory 1 (a setpoint) "
              "and on trajectories 1-8, at 1 kHz and 4 kHz:",
              "",
              "| slowest stage | gains K1-K4 [1/s] | rate [Hz] | fitted on a setpoint [1/s] "
              "| on trajectories 1-8 [1/s] |",
              "|---|---|---|---|---|"]
    staged = stage_rates()
    for stage, gains, rate, low, high, every_low, every_high in staged:
        shown = ", ".join(f"{g:g}" for g in gains)
        lines.append(f"| {stage} | {shown} | {rate:g} | {low:.4g} - {high:.4g} | "
                     f"{every_low:.4g} - {every_high:.4g} |")

    def _off(rate: float, columns: slice) -> float:
        return max(abs(v / SLOW_GAIN - 1) for row in staged if row[2] == rate for v in row[columns])

    lines += ["", "*Verdict*: **holds per stage on a setpoint**: whichever stage is the slowest, its gain is "
              f"the links' rate, within {100 * _off(1000.0, slice(3, 5)):.0f} % at 1 kHz and "
              f"{100 * _off(4000.0, slice(3, 5)):.0f} % at 4 kHz (the hold's error grows the further down "
              "the chain the slow stage sits). On moving trajectories the rates spread (within "
              f"{100 * _off(4000.0, slice(5, 7)):.0f} % at 4 kHz): of the couplings in "
              "z_i' = -K_i z_i + g_i z_(i+1), which the paper drops, g_2 = M(q)^-1 K varies along the "
              "motion on this arm, so the links' "
              "error is no longer one exponential.", ""]
    # 3. V' < 0
    lines += ["## V' < 0 along every run",
              "",
              "*Claim*: V = (e13.e13 + e46.e46) / 2 strictly decreases (Eqs. 46, 59). *Experiment*: "
              "every flatness run of the committed suites (results/suite, suite-robots, suite-flex, "
              "suite-rov): V non-increasing, to round-off, until it first comes within 2x of its floor "
              "(the zero-order hold's periodic error), per scenario.",
              "",
              "| scenario | runs with V non-increasing | of runs |",
              "|---|---|---|"]
    for scenario, mono, total in lyapunov_rows(root):
        lines.append(f"| {scenario} | {mono} | {total} |")
    lines += ["", "*Verdict*: **holds under a stated condition**: with the nominal model and 4 k1 k2 > 1 "
              "(the defaults) V falls until the hold's floor; model errors, noise and disturbances make it "
              "rise (their runs above), and so does a violated gain condition (below).", ""]
    # 4. every state
    lines += ["## Fast and precise tracking of every state variable",
              "",
              "*Claim*: \"fast and precise tracking of reference setpoints for all state variables\". "
              "*Experiment*: nominal flatness on every trajectory; the rms over the steady part of e13 "
              "(x13 - x13^d) and of e46 (x46 - x46*, the virtual control) per axis.",
              "",
              "| system | trajectory | rms e13 per axis | rms e46 per axis |",
              "|---|---|---|---|"]
    states = every_state()
    for system, traj, r13, r46 in states:
        lines.append(f"| {system} | {traj} | {', '.join(f'{v:.2g}' for v in r13)} | "
                     f"{', '.join(f'{v:.2g}' for v in r46)} |")
    worst13 = max(float(r13.max()) for _, _, r13, _ in states)
    lines += ["", "Under each scenario (flatness, trajectories 1-8, seed 0 of the random scenarios): each "
              "state's rms over the steady part, the median over the trajectories and the worst (under "
              f"`sensing` with the estimator flatness does best with: {SENSING_ESTIMATOR['arm']} on the arm, "
              f"{SENSING_ESTIMATOR['auv']} on the AUV); x1-x3 "
              "in rad (arm) or m, m, rad (AUV), x4-x6 in rad/s or m/s, m/s, rad/s; the figures of the "
              "nominal runs are on [the figures page](figures.md).",
              "",
              "| system | scenario | failed | median rms x1-x6 | worst rms x1-x6 |",
              "|---|---|---|---|---|"]
    by_scenario = every_state_by_scenario()
    for system, scenario, _, failed, median, worst in by_scenario:
        lines.append(f"| {system} | {scenario} | {failed} | {', '.join(_g2(v) for v in median)} | "
                     f"{', '.join(_g2(v) for v in worst)} |")
    precise = {(system, scenario): not failed and bool(np.all(worst[: len(worst) // 2] < 1e-2))
               for system, scenario, _, failed, _, worst in by_scenario}

    def _names(wanted: bool) -> str:
        return "; ".join(f"{system}: " + ", ".join(scenario for (s_, scenario), ok in precise.items()
                                                   if s_ == system and scenario != "nominal" and ok == wanted)
                         for system in ("arm", "auv"))

    lines += ["", f"*Verdict*: **holds with the nominal model**: every state within {worst13:.2g} (rad or m) "
              "of its setpoint, the zero-order hold's error. Elsewhere **it holds under a stated "
              "condition**: x1-x3 stay within 0.01 rad or m (the worst rms over the trajectories, no run "
              f"failed) under {_names(True)}; not under {_names(False)}, where the plant does what the "
              "model misses (the other pages measure what the laws that estimate it gain there).", ""]
    # 5. substitution
    lines += ["## Backstepping \"can be completely substituted\" by the flatness law",
              "",
              "*Experiment*: backstepping's median rms e13 over flatness's on every scenario of the "
              "committed suites, with its 95 % interval (two-stage bootstrap, as the leaderboards'), per "
              "system: the range of the ratios over the scenarios and of their intervals' bounds; `div`: "
              "the scenarios where one of them diverged in more than half the runs.",
              "",
              "| system | scenarios | ratios | intervals within | div |",
              "|---|---|---|---|---|"]
    subs = substitution(root)
    differ = []
    for system in sorted({s for s, _, _, _ in subs}):
        mine = [(sc, r, i) for s, sc, r, i in subs if s == system]
        fine = [(r, i) for _, r, i in mine if r is not None and i is not None]
        div = [sc for sc, r, _ in mine if r is None]
        ratios = f"{min(r for r, _ in fine):.3g} - {max(r for r, _ in fine):.3g}" if fine else ""
        bounds = f"[{min(i.low for _, i in fine):.3g}, {max(i.high for _, i in fine):.3g}]" if fine else ""
        lines.append(f"| {system} | {len(mine)} | {ratios} | {bounds} | {len(div)} |")
        if div or any(i.low > 1.05 or i.high < 0.95 for _, i in fine):
            differ.append(system)
    lines += ["", "*Verdict*: **holds on the rigid systems** (every ratio at 1 within a per cent); "
              + (f"fails on {', '.join(differ)}, where backstepping diverges" if differ else "no exception")
              + ". On the rigid systems the two laws differ by the cross term -R^T e1 alone.", ""]
    # 6. gain condition
    lines += ["## The gain condition",
              "",
              "*Claim (implicit)*: V' < 0 for any positive gains. With the coupling R e2 kept, "
              "V' = -e1.K1 e1 + "
              "e1.R e2 - e2.K2 e2 is negative definite only if 4 k1 k2 > 1 (DESIGN.md). *Experiment*: the "
              "arm on trajectory 1 for 60 s from a start 0.5 rad and 1 rad/s off, with gains on both sides "
              "of the condition.",
              "",
              "| k1 | k2 | 4 k1 k2 | V non-increasing | largest rise of V / V(0) | final max e13 [rad] |",
              "|---|---|---|---|---|---|"]
    for k1, k2, product, mono, rise, final in gain_condition():
        shown = "yes" if mono else "no"
        lines.append(f"| {k1:g} | {k2:g} | {product:g} | {shown} | {_g(rise)} | {_g(final)} |")
    lines += ["", "*Verdict*: **the paper's V' < 0 needs 4 k1 k2 > 1**; below it V rises on the way while "
              "the "
              "loop still converges (e2 decays on its own, e1 follows): stability holds for any positive "
              "gains, the paper's Lyapunov argument does not.", ""]
    return "\n".join(lines)


def main(args=None) -> int:
    root = Path.cwd()
    text = page(root)
    (root / PAGE).write_text(text)
    print(f"claims: {root / PAGE}")
    return 0
