"""Rewrite what the documentation and the committed suites show from the committed rows.

    python docs/update_tables.py

After regenerating a committed suite (``python -m bench suite ... --out results/suite...``) or
changing how tables are made: each suite's ``leaderboard.md`` is rewritten from its rows
(``bench.suite.board_text``, what the suite itself writes), and every generated block of the
documentation's pages and the README (``<!-- NAME -->`` ... ``<!-- /NAME -->``) from the rows it
shows. tests/test_docs.py fails whenever one of them is not what the code makes of the rows.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench.leaderboard import (  # noqa: E402
    compute_table,
    estimation_table,
    headline_table,
    leaderboard,
    ratio_table,
    score_table,
    sensing_headline,
    sensing_table,
)
from bench.learn import training_table  # noqa: E402
from bench.suite import board_text, read_rows  # noqa: E402

SUITES = {name: REPO / "results" / name for name in ("suite", "suite-robots", "suite-flex", "suite-mpc",
                                                      "suite-rov", "suite-learned", "suite-real",
                                                      "suite-sensing")}


def _rows(*names: str) -> list[dict]:
    return [row for name in names for row in read_rows(SUITES[name] / "results.jsonl")]


def held_out(rows: list[dict]) -> list[dict]:
    """The rows of the learned policies' held-out trajectory (bench.learn.HELD_OUT)."""
    from bench.learn import HELD_OUT

    return [row for row in rows if row["trajectory"] == HELD_OUT[0]]


#: README block -> how it is made
BLOCKS = {
    "leaderboard": lambda: leaderboard(_rows("suite")),
    "leaderboard:robots": lambda: leaderboard(_rows("suite-robots")),
    "leaderboard:flex": lambda: leaderboard(_rows("suite-flex")),
    "leaderboard:mpc": lambda: leaderboard(_rows("suite-mpc")),
    "ratios": lambda: ratio_table(_rows("suite", "suite-robots", "suite-flex")),
    "ratios:mpc": lambda: ratio_table(_rows("suite-mpc")),
    "compute": lambda: compute_table(_rows("suite", "suite-robots", "suite-flex")),
    "compute:mpc": lambda: compute_table(_rows("suite-mpc")),
    "leaderboard:rov": lambda: leaderboard(_rows("suite-rov")),
    "ratios:rov": lambda: ratio_table(_rows("suite-rov")),
    "compute:rov": lambda: compute_table(_rows("suite-rov")),
    "leaderboard:learned": lambda: leaderboard(_rows("suite-learned")),
    "ratios:learned": lambda: ratio_table(_rows("suite-learned")),
    "ratios:learned-held-out": lambda: ratio_table(held_out(_rows("suite-learned"))),
    "compute:learned": lambda: compute_table(_rows("suite-learned")),
    "learned:training": lambda: training_table(),
    "leaderboard:real": lambda: leaderboard(_rows("suite-real")),
    "ratios:real": lambda: ratio_table(_rows("suite-real")),
    "compute:real": lambda: compute_table(_rows("suite-real")),
    "scores": lambda: score_table(_rows("suite", "suite-robots", "suite-flex", "suite-rov")),
    "scores:flex": lambda: score_table(_rows("suite-flex")),
    "scores:rov": lambda: score_table(_rows("suite-rov")),
    "scores:mpc": lambda: score_table(_rows("suite-mpc")),
    "scores:learned": lambda: score_table(_rows("suite-learned")),
    "scores:real": lambda: score_table(_rows("suite-real")),
    "scores:sensing": lambda: score_table(_rows("suite-sensing")),
    "sensing:laws": lambda: sensing_table(_rows("suite-sensing"), "sensing"),
    "sensing:laws-real": lambda: sensing_table(_rows("suite-sensing"), "sensing+real"),
    "sensing:errors": lambda: estimation_table(_rows("suite-sensing")),
    "sensing:headline": lambda: sensing_headline(_rows("suite-sensing")),
    "headline": lambda: headline_table(_rows("suite", "suite-robots", "suite-flex", "suite-rov",
                                             "suite-real")),
}


#: the pages that hold generated blocks
PAGES = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]


def main() -> None:
    for folder in SUITES.values():
        (folder / "leaderboard.md").write_text(board_text(read_rows(folder / "results.jsonl")))
    found = set()
    for page in PAGES:
        text = page.read_text()
        for name, make in BLOCKS.items():
            pattern = re.compile(rf"(<!-- {re.escape(name)} -->\n)(.*?)(<!-- /{re.escape(name)} -->)", re.S)
            if pattern.search(text):
                found.add(name)
                body = make().strip()
                text = pattern.sub(lambda m, body=body: m.group(1) + body + "\n" + m.group(3), text)
        page.write_text(text)
    missing = sorted(set(BLOCKS) - found)
    if missing:
        raise SystemExit(f"no page has the block(s) {', '.join(missing)}")


if __name__ == "__main__":
    main()
