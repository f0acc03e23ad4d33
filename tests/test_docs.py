"""The README and the documentation cannot rot: their commands, example output, code and tables
are what the code does, and the API reference lists the public API.

The site itself is built by ``.ci/run`` (``sphinx-build -W -n``: warnings are errors, every
cross-reference checked); these tests hold the pages' content to the code.
"""

from __future__ import annotations

import importlib
import re
import shlex
import sys

import pytest

from bench.table import markdown_table
from conftest import REPO, run_bench

README = (REPO / "README.md").read_text()
PAGES = {path: path.read_text() for path in [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md"))]
         if "_build" not in path.parts}
MAIN_COMMAND = "pip install . && python -m bench arm --traj 3"
TEST_COMMAND = 'pip install -c constraints-test.txt ".[test]" && pytest'
DOCS_COMMAND = 'pip install ".[docs]" && sphinx-build -W -n -b html docs docs/_build/html'


def between(marker: str) -> str:
    """The one generated block ``marker`` of the README or a page of the documentation."""
    block = re.compile(rf"^<!-- {re.escape(marker)} -->\n(.*?)^<!-- /{re.escape(marker)} -->", re.S | re.M)
    found = [m.group(1) for text in PAGES.values() for m in block.finditer(text)]
    assert len(found) == 1, f"{len(found)} blocks {marker} in the README and docs/ (one expected)"
    return found[0]


def test_readme_gives_the_two_commands_and_ci_runs_the_test_command():
    blocks = re.findall(r"```console\n(.*?)```", README, re.S)
    assert MAIN_COMMAND in [b.strip() for b in blocks]
    assert TEST_COMMAND in [b.strip() for b in blocks]
    ci = (REPO / ".ci" / "run").read_text()
    assert TEST_COMMAND in [line.strip() for line in ci.splitlines()]


def test_readme_is_a_front_door_and_ci_builds_the_documentation_by_its_command():
    assert len(README.splitlines()) <= 200
    assert DOCS_COMMAND in [b.strip() for b in re.findall(r"```console\n(.*?)```", README, re.S)]
    ci = (REPO / ".ci" / "run").read_text()
    assert 'pip install --quiet -c constraints-test.txt ".[docs]"' in ci
    assert re.search(r"^sphinx-build -W -n .*-b html docs ", ci, re.M)  # the README's build, -W
    for link in re.findall(r"\]\((docs/[^)#]+)", README):  # every page the README links to exists
        assert (REPO / link).is_file(), link


def _rows(text: str) -> dict[str, str]:
    return {line[:45].strip(): line[45:].strip() for line in text.splitlines() if line.startswith("  ")}


def test_example_output_is_what_the_command_prints(tmp_path):
    block = between("readme-example").strip().removeprefix("```console\n").removesuffix("```").strip()
    command, *shown = block.splitlines()
    assert command == "$ python -m bench arm --traj 3"
    proc = run_bench(*command.split()[4:], cwd=tmp_path)  # after "$ python -m bench"
    assert proc.returncode == 0, proc.stderr
    printed = proc.stdout.strip().splitlines()
    assert len(printed) == len(shown)
    for got, want in zip(printed, shown, strict=True):
        if want.lstrip().startswith(("wall time", "controller step")):
            continue  # machine dependent
        if want.startswith("  "):
            label_w, value_w = want[:45].strip(), want[45:].strip()
            label_g, value_g = got[:45].strip(), got[45:].strip()
            assert label_g == label_w
            if value_w in ("yes", "no"):
                assert value_g == value_w
            else:
                assert float(value_g) == pytest.approx(float(value_w), rel=1e-4, abs=1e-12)
        else:
            assert got == want


@pytest.mark.ci  # four systems' nominal runs: .ci/run runs it, not the quick command
def test_metrics_tables_are_what_bench_table_prints(nominal_arm_runs, nominal_auv_runs, nominal_robot_runs):
    by_system = {"arm": nominal_arm_runs, "auv": nominal_auv_runs}
    for name in ("ur5", "panda"):
        by_system[name] = {n: r for (robot, n), r in nominal_robot_runs.items() if robot == name}
    for system, runs in by_system.items():
        metrics = {n: result.metrics for n, result in runs.items()}
        assert between(f"table:{system}").strip() == markdown_table(system, metrics)


@pytest.mark.parametrize("system", ["arm", "auv", "ur5", "rov"])
def test_trajectory_lists_match_the_code(tmp_path, system):
    listed = run_bench(system, "--list", cwd=tmp_path).stdout.splitlines()[1:]
    rows = {line.split()[0]: line.strip()[3:].strip() for line in listed}
    block = between(f"trajectories:{'robots' if system == 'ur5' else system}")
    for number, purpose in rows.items():
        assert f"| {number} | {purpose} |" in block


SUITE = REPO / "results" / "suite" / "results.jsonl"


SUITE_ROBOTS = REPO / "results" / "suite-robots" / "results.jsonl"
SUITE_FLEX = REPO / "results" / "suite-flex" / "results.jsonl"
SUITE_MPC = REPO / "results" / "suite-mpc" / "results.jsonl"
SUITE_ROV = REPO / "results" / "suite-rov" / "results.jsonl"
SUITE_LEARNED = REPO / "results" / "suite-learned" / "results.jsonl"
SUITE_REAL = REPO / "results" / "suite-real" / "results.jsonl"
SUITE_SENSING = REPO / "results" / "suite-sensing" / "results.jsonl"


@pytest.mark.parametrize("marker, results, size", [("leaderboard", SUITE, 1080),
                                                   ("leaderboard:robots", SUITE_ROBOTS, 1152),
                                                   ("leaderboard:flex", SUITE_FLEX, 1008),
                                                   ("leaderboard:mpc", SUITE_MPC, 864),
                                                   ("leaderboard:rov", SUITE_ROV, 560),
                                                   ("leaderboard:learned", SUITE_LEARNED, 576),
                                                   ("leaderboard:real", SUITE_REAL, 2192)])
def test_readme_leaderboard_is_the_suites_leaderboard_of_the_committed_rows(marker, results, size):
    from bench.leaderboard import leaderboard
    from bench.suite import board_text, read_rows

    rows = read_rows(results)
    assert len(rows) == size  # the matrix, complete
    assert all(row["compute"]["steps"] > 0 for row in rows)  # every row says what it cost
    assert between(marker).strip() == leaderboard(rows).strip()
    assert (results.parent / "leaderboard.md").read_text() == board_text(rows)  # what the suite writes


def test_the_sensing_tables_are_those_of_the_committed_rows():
    """docs/sensing.md's tables and the README's sensing headline, from results/suite-sensing:
    every system x law x estimator x sensing, sensing+real x trajectory (x 2 seeds on the vehicles)."""
    from bench.leaderboard import estimation_table, sensing_headline, sensing_table
    from bench.suite import board_text, read_rows

    rows = read_rows(SUITE_SENSING)
    assert len(rows) == 3776  # the matrix, complete
    assert all(row["compute"]["steps"] > 0 for row in rows)
    assert between("sensing:laws").strip() == sensing_table(rows, "sensing").strip()
    assert between("sensing:laws-real").strip() == sensing_table(rows, "sensing+real").strip()
    assert between("sensing:errors").strip() == estimation_table(rows).strip()
    assert between("sensing:headline").strip() == sensing_headline(rows).strip()
    assert (SUITE_SENSING.parent / "leaderboard.md").read_text() == board_text(rows)


def test_the_learned_pages_training_table_is_that_of_the_committed_policies():
    from bench.learn import training_table

    assert between("learned:training").strip() == training_table().strip()


def test_readme_headline_is_that_of_the_committed_rows():
    from bench.leaderboard import headline_table
    from bench.suite import read_rows

    rows = [r for path in (SUITE, SUITE_ROBOTS, SUITE_FLEX, SUITE_ROV, SUITE_REAL) for r in read_rows(path)]
    block = re.search(r"<!-- headline -->\n(.*?)<!-- /headline -->", README, re.S)
    assert block and block.group(1).strip() == headline_table(rows).strip()


@pytest.mark.parametrize("marker, suites", [("ratios", (SUITE, SUITE_ROBOTS, SUITE_FLEX)),
                                            ("ratios:mpc", (SUITE_MPC,)),
                                            ("ratios:rov", (SUITE_ROV,)),
                                            ("ratios:learned", (SUITE_LEARNED,)),
                                            ("ratios:real", (SUITE_REAL,))])
def test_readme_ratio_and_compute_tables_are_those_of_the_committed_rows(marker, suites):
    from bench.leaderboard import compute_table, ratio_table
    from bench.suite import read_rows

    rows = [r for path in suites for r in read_rows(path)]
    assert between(marker).strip() == ratio_table(rows).strip()
    compute = marker.replace("ratios", "compute")
    assert between(compute).strip() == compute_table(rows).strip()
    if marker == "ratios:learned":  # and on the trajectory no policy was trained on
        held_out = [r for r in rows if r["trajectory"] == 3]
        assert between("ratios:learned-held-out").strip() == ratio_table(held_out).strip()


# nine in the quick command, the other fifteen in .ci/run (pytest -m ci)
IN_CI = ("arm/pd/noise/2/1", "arm/ctc/slow/7/0", "panda/flatness/mismatch/4/0",
         "flexarm-stiff/flat-ff-pd/noise/5/1", "arm/adaptive/mismatch/4/0", "auv/flatness-dob/bias/3/0",
         "ur5/smc/noise/6/2", "flexarm-stiff/flatness-i/disturbance/2/0", "arm/mpc/noise/5/2",
         "auv/learned/noise/3/1", "auv/flatness/actuators/5/0", "rov/smc/real/2/2",
         "flexarm-stiff/composite/real/4/0", "ur5/adaptive/friction/6/0",
         "rov/smc/sensing+real/2/1/estimator=ekf")


@pytest.mark.parametrize("key", ["arm/flatness/mismatch/3/0", "auv/backstepping/disturbance/5/0",
                                 "ur5/pd/saturation/8/0", "flexarm/flatness/nominal/3/0",
                                 "arm/learned/mismatch/3/0", "arm/flatness-dob/real/3/1",
                                 "panda/flatness/friction/3/0",
                                 "auv/flatness/sensing/3/1/estimator=ekf",
                                 "panda/flatness-dob/sensing+real/3/0/estimator=flat-kf",
                                 *(pytest.param(key, marks=pytest.mark.ci) for key in IN_CI)])
def test_committed_suite_rows_are_current(key):
    """Rerun a few committed rows: the same metrics as the code gives now (to 1e-9 relative, so
    that another CPU's last-bit differences in vectorised math do not count as stale)."""
    from bench.suite import read_rows
    from flatloops.runner.evaluation import run_row
    from flatloops.runner.rows import case_key

    real = key.split("/")[2] in ("friction", "actuators", "real")
    results = (SUITE_SENSING if "/estimator=" in key else SUITE_REAL if real
               else SUITE_MPC if "/mpc/" in key else SUITE_LEARNED if "/learned/" in key
               else SUITE if key.startswith(("arm", "auv"))
               else SUITE_FLEX if key.startswith("flexarm") else SUITE_ROBOTS)
    (row,) = [r for r in read_rows(results) if case_key(r) == key]
    fields = ("system", "controller", "scenario", "trajectory", "seed", "estimator")
    case = {k: row[k] for k in fields if k in row}
    fresh = run_row(case, None, None)["metrics"]
    assert fresh.keys() == row["metrics"].keys()
    for name, value in row["metrics"].items():
        if isinstance(value, (float, list)):
            assert fresh[name] == pytest.approx(value, rel=1e-9), name
        else:
            assert fresh[name] == value, name


# -- the user guide's code ----------------------------------------------------------------------

#: a fenced block, with the line before it (``<!-- fragment -->`` marks a block that is part of
#: a larger example: compiled, not run)
BLOCK = re.compile(r"(?:^(<!-- fragment -->)\n)?^```(\w+)\n(.*?)^```", re.S | re.M)


def _blocks(language: str) -> list[tuple[str, str, bool]]:
    return [(path.relative_to(REPO).as_posix(), m.group(3), bool(m.group(1))) for path, text in PAGES.items()
            for m in BLOCK.finditer(text) if m.group(2) == language]


PYTHON_PAGES = sorted({page for page, _, _ in _blocks("python")})


@pytest.mark.parametrize("page", PYTHON_PAGES)
def test_the_python_of_a_page_runs(page, tmp_path, monkeypatch):
    """Every Python block of a page runs, in order and in one namespace (as a reader would paste
    them); a block that opens with ``# pkg/module.py`` is written to that file and imported,
    as the page tells its reader to do."""
    monkeypatch.chdir(REPO)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}:{REPO}")  # a page's processes import its modules too
    namespace: dict = {"__name__": "__docs__"}
    for _, code, fragment in [b for b in _blocks("python") if b[0] == page]:
        compiled = compile(code, f"{page} block", "exec")
        if fragment:
            continue
        first = code.splitlines()[0]
        if re.fullmatch(r"# [\w/]+\.py", first):
            module = tmp_path / first[2:]
            module.parent.mkdir(parents=True, exist_ok=True)
            (module.parent / "__init__.py").touch()
            module.write_text(code)
            name = first[2:].removesuffix(".py").replace("/", ".")
            namespace.update(vars(importlib.import_module(name)))
            continue
        exec(compiled, namespace)
    for name in [m for m in sys.modules if m == "mypkg" or m.startswith("mypkg.")]:
        del sys.modules[name]


def _indented(text: str) -> list[str]:
    """The indented code blocks of a Markdown page (four spaces, after a blank line)."""
    return re.findall(r"(?:^|\n\n)((?: {4}.*\n?)+)", text)


#: pages whose console blocks another test runs, line by line (they build what they then use)
RUN_ELSEWHERE = {"docs/other-tools.md": "tests/test_fmu.py"}


def _bench_commands() -> list[tuple[str, str]]:
    commands = []
    indented = [(path.relative_to(REPO).as_posix(), "\n".join(line[4:] for line in block.splitlines()), False)
                for path, text in PAGES.items() for block in _indented(text)]
    for page, code, _ in _blocks("console") + _blocks("bash") + indented:
        if "[--" in code:  # a synopsis, not a command
            continue
        if page in RUN_ELSEWHERE:  # its commands need what an earlier one builds: run there, in order
            continue
        for line in code.replace("\\\n", " ").splitlines():
            line = line.split("   #")[0].strip().removeprefix("$ ")
            for part in line.split(" && "):
                if part.startswith(("python -m bench", "flatloops-bench")):
                    commands.append((page, part))
    return commands


@pytest.mark.parametrize("page, command", _bench_commands(), ids=lambda v: v if " " not in v else None)
def test_every_documented_command_line_is_one_the_command_line_takes(page, command, tmp_path, monkeypatch):
    """Each ``python -m bench ...`` of the pages' console blocks parses: a renamed or removed
    option fails here. (Parsed, not run: the examples that run are checked above and below.)"""
    from bench.cli import _build_parser

    (tmp_path / "mypkg").mkdir()
    (tmp_path / "mypkg" / "__init__.py").touch()
    (tmp_path / "mypkg" / "ctrl.py").write_text(
        "from flatloops.controllers import PD\n\n\nclass MyController(PD):\n    name = 'mine'\n")
    (tmp_path / "mypkg" / "est.py").write_text(
        "from flatloops.estimators import JointKalman\n\n\nclass LastEncoder(JointKalman):\n"
        "    name = 'last-encoder'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    words = shlex.split(command)
    argv = words[3:] if words[0] == "python" else words[1:]
    parser, _ = _build_parser()
    parser.parse_args([w for w in argv if w != "--debug"])


def test_some_commands_are_checked():
    assert len(_bench_commands()) >= 15 and len(PYTHON_PAGES) >= 3


# -- the API reference --------------------------------------------------------------------------

def test_the_api_reference_lists_the_public_api():
    """``api/flatloops.rst`` lists exactly ``flatloops.__all__``; each public subpackage has its
    page, and every name of its ``__all__`` exists."""
    import flatloops

    listed = re.findall(r"\* - ``flatloops\.(\w+)``", (REPO / "docs" / "api" / "flatloops.rst").read_text())
    assert sorted(listed) == sorted(flatloops.__all__)
    sys.path.insert(0, str(REPO / "docs"))
    try:
        conf = importlib.import_module("conf")
    finally:
        sys.path.remove(str(REPO / "docs"))
    for package in conf.PUBLIC_PACKAGES + conf.PUBLIC_MODULES:
        page = REPO / "docs" / "api" / f"{package.split('.')[1]}.rst"
        assert f".. automodule:: {package}" in page.read_text(), page
        module = importlib.import_module(package)
        for name in getattr(module, "__all__", []):
            assert hasattr(module, name), f"{package}.__all__ names {name}, which it lacks"
    index = (REPO / "docs" / "api" / "index.md").read_text()
    for page in (REPO / "docs" / "api").glob("*.rst"):
        assert page.stem in index, f"{page.name} is in no toctree"
