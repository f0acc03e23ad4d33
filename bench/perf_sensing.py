"""``python -m bench perf``'s sensing figures: what the sensors and each built-in estimator cost
a batch of the suite, over the same batch without sensing, measured in one process, alternated
(the machine's drift hits all alike), the best of ``repeat`` rounds, as ratios.

A batch is :data:`COPIES` copies (trajectories 1-8, seeds 0-...) of :data:`DURATION` s with
flatness, as the suite batches them; ``suite`` is the mean over the estimators the committed
sensing suite runs per system (truth and every built-in one the system supports): what that suite
costs over the same matrix without sensing. Target: at most 2x.
"""

from __future__ import annotations

import time

from flatloops.estimators import built_in_for
from flatloops.runner.batch_rows import simulate_started
from flatloops.runner.case import start_case

COPIES, DURATION = 32, 4.0
TARGET = 2.0


def _batch(system: str, scenario: str, estimator) -> float:
    """One batch's wall time [s] (its start excluded)."""
    started = [start_case(system, 1 + i % 8, DURATION, scenarios=(scenario,), estimator=estimator, seed=i)
               for i in range(COPIES)]
    try:
        begun = time.perf_counter()
        simulate_started(started)
        return time.perf_counter() - begun
    finally:
        for s in started:
            s.case.plant.close()


def measure(system: str, repeat: int) -> dict[str, float]:
    """Each estimator's batch over the nominal one (``truth`` included), and the suite's mean."""
    estimators = built_in_for(system)
    best: dict[str, float] = {}
    for _ in range(repeat):  # alternated rounds
        for name in ("nominal", *estimators):
            seconds = (_batch(system, "nominal", None) if name == "nominal"
                       else _batch(system, "sensing", name))
            best[name] = min(best.get(name, float("inf")), seconds)
    out = {name: best[name] / best["nominal"] for name in estimators}
    out["suite"] = sum(out.values()) / len(estimators)
    return out


def print_sensing(systems, repeat: int) -> None:
    print(f"sensing: a {COPIES}-copy {DURATION:g}-s batch under sensing over the same batch without it "
          f"(the suite: the mean over its estimators; target <= {TARGET:g}x)")
    for name in systems:
        f = measure(name, max(2, repeat))
        cells = [f"{est} {ratio:.2f}x" for est, ratio in f.items() if est != "suite"]
        verdict = "within" if f["suite"] <= TARGET else "OVER"
        print(f"  {name}: {', '.join(cells)}; suite {f['suite']:.2f}x ({verdict} the target)", flush=True)
