"""``python -m bench compare A B``: a paired comparison of two controllers over the same cases
(:mod:`flatloops.runner.comparison`), from a suite's rows (``--results DIR``) or run here as the
suite runs them; per system, then over every system given."""

from __future__ import annotations

import argparse
from pathlib import Path

from flatloops.controllers import resolve
from flatloops.errors import InvalidParameter
from flatloops.runner.comparison import compare_rows


def _rows_of(args: argparse.Namespace, spec: str) -> list[dict]:
    if args.results is not None:
        from flatloops.runner.results import RESULTS, read_results

        folder = Path(args.results)
        results = folder / RESULTS if folder.is_dir() else folder
        if not results.exists():
            raise InvalidParameter(f"--results {str(folder)!r}: no {RESULTS} there; give a suite's --out "
                                   "folder")
        label = resolve(spec).label
        rows = [r for r in read_results(results).rows if r["controller"] == label]
        if not rows:
            raise InvalidParameter(f"--results {str(folder)!r} has no rows of controller {label!r}")
        return [r for r in rows if r["system"] in args.systems and r["scenario"] in args.scenarios]
    from flatloops.runner.evaluation import evaluate

    return evaluate(spec, args.systems, args.trajs, args.scenarios, args.seeds, args.duration, jobs=args.jobs)


def main(args: argparse.Namespace) -> int:
    a, b = resolve(args.a).label, resolve(args.b).label
    if a == b:
        raise InvalidParameter(f"{args.a!r} and {args.b!r} are the same controller ({a!r}): compare two")
    rows_a, rows_b = _rows_of(args, args.a), _rows_of(args, args.b)
    systems = [s for s in args.systems if any(r["system"] == s for r in rows_a)]
    groups = [(s, [s]) for s in systems] + ([("every system given", systems)] if len(systems) > 1 else [])
    for title, members in groups:
        print(f"{a} against {b}, {title} ({', '.join(args.scenarios)}):")
        comparison = compare_rows([r for r in rows_a if r["system"] in members],
                                  [r for r in rows_b if r["system"] in members], a, b)
        for line in comparison.lines():
            print(line)
    return 0
