"""``python -m bench suite``: the matrix of systems x controllers x scenarios x trajectories
(x seeds for random scenarios), run in parallel processes or on Ray (:mod:`bench.executors`).

Each finished run is appended to ``OUT/results.jsonl`` as one complete line (flushed and
synced), so an interruption leaves only whole rows (and at most a torn last line, which
``--resume`` cuts off with a notice); ``--resume`` skips the rows already there. The suite's
settings are stored in ``OUT/suite.json``; resuming with other settings is refused, naming the
setting (see :mod:`flatloops.runner.results`), and resuming with a matrix that does not contain every
row already there is refused, naming one (a larger matrix extends the suite), so that the
leaderboard is always that of one whole matrix. Workers end when the suite's process dies, even
by ``kill -9``.
``OUT/leaderboard.md`` is written (atomically) from all rows at the end, and recordings only
with ``--record`` (``OUT/recordings/``).
"""

from __future__ import annotations

import argparse
import os
import sys
from functools import partial
from pathlib import Path

from bench.executors import DEFAULT_TIMEOUT, EXECUTORS, each
from bench.exit_codes import EXIT_RUN_FAILED
from bench.leaderboard import (
    _scenario_order,
    compute_table,
    estimation_table,
    leaderboard,
    ratio_table,
    score_table,
    sensing_table,
)
from flatloops.controllers import CONTROLLERS, resolve
from flatloops.controllers.loading import check_parameters
from flatloops.errors import InvalidParameter
from flatloops.runner.batch_rows import plan
from flatloops.runner.evaluation import case_conditions, matrix, run_row, run_rows
from flatloops.runner.results import RESULTS, RowWriter, check_manifest, drop_torn_tail, read_results
from flatloops.runner.rows import case_key
from flatloops.runner.sim import check_timing
from flatloops.systems import SYSTEMS
from flatloops.util.io import ensure_writable, write_text

LEADERBOARD = "leaderboard.md"


def default_controllers() -> list[str]:
    """The built-ins the suite runs when no ``--controllers`` are named (``in_default_suite``)."""
    return [name for name in CONTROLLERS.keys() if getattr(CONTROLLERS.get(name), "in_default_suite", True)]


def parse_trajectories(text: str) -> list[int]:
    """``"1-8"``, ``"3"``, ``"1,3,5-6"`` -> sorted numbers in 1..8; a number given twice (also
    through overlapping ranges) is refused."""
    numbers: set[int] = set()
    for part in text.split(","):
        try:
            lo, dash, hi = part.strip().partition("-")
            a, b = int(lo), int(hi if dash else lo)
        except ValueError:
            raise InvalidParameter(f"{text!r} is not a range like 1-8, 3 or 1,3,5-6") from None
        if not (1 <= a <= b <= 8):
            raise InvalidParameter(f"{text!r}: trajectories are numbered 1-8, low to high")
        twice = numbers & set(range(a, b + 1))
        if twice:
            raise InvalidParameter(f"{text!r} names trajectory {min(twice)} twice; give each once")
        numbers.update(range(a, b + 1))
    return sorted(numbers)


class Progress:
    """On a terminal, a tqdm bar with the rate and the time left; elsewhere (logs, CI) one line
    per finished run. ``done`` runs are already in the results file (``--resume``)."""

    def __init__(self, total: int, done: int):
        self.total, self.finished = total, done
        self.bar = None
        if sys.stderr.isatty():
            import shutil

            from tqdm import tqdm

            size = shutil.get_terminal_size((100, 24))  # (a terminal that reports 0 x 0 hides the bar)
            self.bar = tqdm(total=total, initial=done, unit="run", file=sys.stderr, ncols=size.columns or 100,
                            nrows=size.lines or 24, smoothing=0.05)

    def __call__(self, case: dict, row: dict) -> None:
        self.finished += 1
        rms = (row["metrics"] or {}).get("rms_e13")
        text = (f"{case_key(case)}: {row['status']}, rms_e13 {'n/a' if rms is None else f'{rms:.3g}'} "
                f"({row['wall_time']:.1f} s)")
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=False)
            self.bar.update(1)
        else:
            sys.stderr.write(f"[{self.finished:>4}/{self.total} {text}]\n")
            sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def read_rows(path: Path) -> list[dict]:
    """The rows of a results file (see :func:`flatloops.runner.results.read_results`)."""
    return read_results(path).rows


def suite_settings(args: argparse.Namespace) -> dict:
    """The settings every row of a suite shares, stored in its manifest: resuming with others is
    refused (``duration`` None: each system's default)."""
    from flatloops.runner.case import DEFAULT_RATE

    settings = {"duration": args.duration, "rate": DEFAULT_RATE, "k1": None, "k2": None, "match": True}
    return dict(settings, params=args.param) if getattr(args, "param", None) else settings


def run_suite(args: argparse.Namespace) -> int:
    out = Path(args.out)
    named = args.controllers is not None  # the default: every built-in, where it applies
    specs = [resolve(c) for c in (args.controllers if named else default_controllers())]
    settings = suite_settings(args)
    for name in args.systems:  # a duration beyond the memory budget is refused before any run
        system = SYSTEMS.get(name)
        check_timing(system.duration if args.duration is None else args.duration, settings["rate"], system.n)
    check_parameters(specs, args.systems, args.param)
    cases = matrix(args.systems, specs, args.scenarios, args.trajs, args.seeds, args.param,
                   getattr(args, "estimators", None))
    if not cases:
        raise InvalidParameter("the matrix is empty; give at least one system, controller, scenario "
                               "and trajectory")
    for spec in specs if named else ():  # a controller the user named is never left out silently
        skipped = [s for s in args.systems if not spec.supports(s)]
        if skipped:
            print(f"suite: controller {spec.label!r} supports {', '.join(spec.systems)}; its "
                  f"{', '.join(skipped)} cases are left out", file=sys.stderr)
    rows = execute(out, cases, settings, args, run_row, "suite", run_rows, case_conditions)
    if rows is None:
        return 130
    board = out / LEADERBOARD
    write_text(board, board_text(rows, specs, args.param))
    print(f"results: {out / RESULTS}\nleaderboard: {board}")
    return exit_code(rows)


def board_text(rows: list[dict], specs=(), params: dict | None = None) -> str:
    """``leaderboard.md`` of a suite's rows: the parameters each controller ran with (if the user
    gave any), the ratio table, the compute-time table (rows that carry it) and the leaderboard."""
    given = ""
    for spec in specs:
        own = spec.own_parameters(params or {})
        if own:
            values = ", ".join(f"{k} = {v}" if isinstance(v, str) else f"{k} = {v:g}" for k, v in own.items())
            given += f"Controller parameters: {values} ({spec.label}).\n\n"
    compute = compute_table(rows)
    compute = f"#### compute time per control step\n\n{compute}\n" if compute else ""
    sensed = sorted({r["scenario"] for r in rows if "estimator" in r}, key=_scenario_order)
    sensing = "".join(f"#### {scenario}: median rms e13 with each estimator\n\n"
                      f"{sensing_table(rows, scenario)}\n" for scenario in sensed)
    if sensed:
        sensing += f"#### the estimators' errors\n\n{estimation_table(rows)}\n"
    scores = f"#### scores over every case (higher is better)\n\n{score_table(rows)}\n"
    ratios = f"#### median rms e13 relative to flatness (below 1: better)\n\n{ratio_table(rows)}\n"
    return "# flatloops leaderboard\n\n" + given + ratios + scores + sensing + compute + leaderboard(rows)


def execute(out: Path, cases: list[dict], settings: dict, args: argparse.Namespace, work,
            what: str, work_batched=None, conditions=None) -> list[dict] | None:
    """Run the ``cases`` not yet in ``out``'s results on the chosen executor, appending each row
    as it comes; return every row, or None when interrupted (the rows so far are kept:
    ``--resume`` finishes). ``work(case, duration, record_dir)`` gives one case's row;
    ``work_batched(cases, duration, record_dir)`` the rows of a batch, planned with
    ``conditions(case)`` (:func:`flatloops.runner.batch_rows.plan`), unless ``--no-batch``."""
    results = ensure_writable(out / RESULTS, "--out")
    if results.exists() and results.stat().st_size and not args.resume:
        raise InvalidParameter(f"{results} exists; pass --resume to finish it or choose another --out")
    found = read_results(results)  # refuses a file that is not whole rows, before touching it
    check_manifest(out, settings, bool(found.rows))
    if found.torn:
        drop_torn_tail(results, found)
        print(f"{what}: dropped the torn last line of {results} (an interrupted write); "
              f"{len(found.rows)} whole rows kept", file=sys.stderr)
    done = {case_key(r) for r in found.rows}
    wanted = {case_key(c) for c in cases}
    outside = [key for key in done if key not in wanted]
    if outside:  # the leaderboard is of one whole matrix, never of leftovers of another
        raise InvalidParameter(f"{results} has {len(outside)} rows outside this {what}'s matrix (e.g. "
                               f"{outside[0]}); resume with a matrix that contains them (a larger one is "
                               "fine), or choose another --out")
    todo = [c for c in cases if case_key(c) not in done]
    record_dir = None
    if getattr(args, "record", False):
        record_dir = str(out / "recordings")
        os.makedirs(record_dir, exist_ok=True)
    total, finished = len(cases), len(cases) - len(todo)
    batched = work_batched is not None and getattr(args, "batch", True)
    if batched:
        tasks = plan(todo, args.duration, conditions, getattr(args, "batch_size", None))
        task_work = work_batched
    else:
        size = 1 if args.executor == "local" else max(1, min(16, len(todo) // (4 * args.jobs)))
        tasks, task_work = [todo[i:i + size] for i in range(0, len(todo), size)], partial(each, work=work)
    print(f"{what}: {total} runs, {finished} already in {results}, {len(todo)} to go on {args.jobs} "
          f"processes{f' in {len(tasks)} batches' if batched else ''}", file=sys.stderr, flush=True)
    interrupted = False
    progress = Progress(total, finished)

    def on_row(case: dict, row: dict) -> None:
        sink.write(row)
        progress(case, row)

    with RowWriter(results) as sink:
        try:
            EXECUTORS.get(args.executor)(tasks, args.duration, record_dir, args.jobs, on_row,
                                         getattr(args, "ray_address", None), task_work,
                                         timeout=getattr(args, "timeout", DEFAULT_TIMEOUT))
        except KeyboardInterrupt:
            interrupted = True
        finally:
            progress.close()
    if interrupted:
        print(f"{what}: interrupted; {progress.finished}/{total} rows are in {results}; "
              "run again with --resume to finish", file=sys.stderr)
        return None
    rows = read_rows(results)
    for row in lost_rows(rows):
        print(f"{what}: {case_key(row)} {row['status']}: {row['failure']}", file=sys.stderr)
    return rows


#: the statuses of runs whose worker was lost (flatloops.runner.pool): a suite, sweep or tune with
#: such a row ends with the exit code of a failed run
LOST = ("timeout", "crashed")


def lost_rows(rows: list[dict]) -> list[dict]:
    """The rows of runs that timed out or crashed their process."""
    return [row for row in rows if row["status"] in LOST]


def exit_code(rows: list[dict]) -> int:
    """0, or 3 (a failed run's) when a run timed out or crashed its process: its line is printed."""
    return EXIT_RUN_FAILED if lost_rows(rows) else 0
