"""``python -m bench suite``: the matrix of systems x controllers x scenarios x trajectories
(x seeds for random scenarios), run in parallel processes.

Each finished run is appended to ``OUT/results.jsonl`` as one complete line (flushed and
synced), so an interruption leaves only whole rows; ``--resume`` skips the rows already there.
``OUT/leaderboard.md`` is written (atomically) from all rows at the end, and recordings only
with ``--record`` (``OUT/recordings/``).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from bench.leaderboard import leaderboard
from flatloops.controllers import resolve
from flatloops.errors import InvalidParameter
from flatloops.evaluation import case_key, matrix, run_row
from flatloops.io import ensure_writable, write_text

RESULTS, LEADERBOARD = "results.jsonl", "leaderboard.md"
RECORDINGS_PER_WORKER = 20


def parse_trajectories(text: str) -> list[int]:
    """``"1-8"``, ``"3"``, ``"1,3,5-6"`` -> sorted numbers in 1..8."""
    numbers: set[int] = set()
    for part in text.split(","):
        try:
            lo, _, hi = part.strip().partition("-")
            a, b = int(lo), int(hi or lo)
        except ValueError:
            raise InvalidParameter(f"{text!r} is not a range like 1-8, 3 or 1,3,5-6") from None
        if not (1 <= a <= b <= 8):
            raise InvalidParameter(f"{text!r}: trajectories are numbered 1-8, low to high")
        numbers.update(range(a, b + 1))
    return sorted(numbers)


def progress(finished: int, total: int, case: dict, row: dict) -> None:
    """A bar redrawn in place on a terminal; one line per finished run otherwise (logs, CI)."""
    rms = (row["metrics"] or {}).get("rms_e13")
    text = (f"{finished:>4}/{total} {case_key(case)}: {row['status']}, rms_e13 "
            f"{'n/a' if rms is None else f'{rms:.3g}'} ({row['wall_time']:.1f} s)")
    if sys.stderr.isatty():
        filled = round(30 * finished / total)
        end = "\n" if finished == total else ""
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {text:<70}{end}")
    else:
        sys.stderr.write(f"[{text}]\n")
    sys.stderr.flush()


def _quiet_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def read_rows(path: Path) -> list[dict]:
    """The complete rows of a results file (a torn last line, if any, is dropped)."""
    rows = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return rows


def run_suite(args: argparse.Namespace) -> int:
    out = Path(args.out)
    results = ensure_writable(out / RESULTS, "--out")
    specs = [resolve(c) for c in args.controllers]
    for spec in specs:
        skipped = [s for s in args.systems if not spec.supports(s)]
        if skipped:
            print(f"suite: controller {spec.label!r} supports {', '.join(spec.systems)}; its "
                  f"{', '.join(skipped)} cases are left out", file=sys.stderr)
    cases = matrix(args.systems, specs, args.scenarios, args.trajs, args.seeds)
    if not cases:
        raise InvalidParameter("the matrix is empty; give at least one system, controller, scenario "
                               "and trajectory")
    if results.exists() and results.stat().st_size and not args.resume:
        raise InvalidParameter(f"{results} exists; pass --resume to finish it or choose another --out")
    existing = read_rows(results)
    if results.exists():  # keep only whole lines: a torn last line from a hard kill goes
        write_text(results, "".join(json.dumps(r) + "\n" for r in existing))
    done = {case_key(r) for r in existing}
    todo = [c for c in cases if case_key(c) not in done]
    record_dir = None
    if args.record:
        record_dir = str(out / "recordings")
        os.makedirs(record_dir, exist_ok=True)
    total, finished = len(cases), len(cases) - len(todo)
    print(f"suite: {total} runs, {finished} already in {results}, {len(todo)} to go on {args.jobs} "
          f"processes", file=sys.stderr, flush=True)
    interrupted = False
    pool_options = {}
    if args.record:  # each Rerun stream leaks two threads and some memory: recycle the workers
        pool_options = {"mp_context": multiprocessing.get_context("spawn"),
                        "max_tasks_per_child": RECORDINGS_PER_WORKER}
    with open(results, "a") as sink, ProcessPoolExecutor(args.jobs, initializer=_quiet_worker,
                                                         **pool_options) as pool:
        pending = {pool.submit(run_row, c, args.duration, record_dir): c for c in todo}
        try:
            while pending:
                ready, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in ready:
                    case = pending.pop(future)
                    row = future.result()
                    sink.write(json.dumps(row) + "\n")
                    sink.flush()
                    os.fsync(sink.fileno())
                    finished += 1
                    progress(finished, total, case, row)
        except KeyboardInterrupt:
            interrupted = True
            for future in pending:
                future.cancel()
    if interrupted:
        print(f"suite: interrupted; {finished}/{total} rows are in {results}; "
              "run again with --resume to finish", file=sys.stderr)
        return 130
    rows = read_rows(results)
    board = out / LEADERBOARD
    write_text(board, "# flatloops leaderboard\n\n" + leaderboard(rows))
    print(f"results: {results}\nleaderboard: {board}")
    return 0
