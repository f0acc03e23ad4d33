"""Bad input, across every command: each of a table of bad or conflicting command lines exits 2
with exactly one line on stderr that names the bad value, prints no traceback, and creates or
changes no file. The cases run in-process (``bench.cli.main``), one fresh folder each, which
holds a finished suite (``done/``) and a previous single run (``runs/``) that must stay byte for
byte as they were."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

from bench.cli import main

SYSTEM_CASES = [  # (arguments after "SYSTEM --traj 3", the text the message must contain)
    (["--duration", "1e9"], "1e+09 s"),
    (["--rate", "1e9"], "1e+09 Hz"),
    (["--duration", "1e200", "--rate", "1e200"], "1e+200"),
    (["--duration", "0"], "0"),
    (["--duration", "-3"], "-3"),
    (["--duration", "nan"], "nan"),
    (["--duration", "inf"], "inf"),
    (["--duration", "ten"], "ten"),
    (["--duration", "1e-9"], "1e-09"),
    (["--rate", "0"], "0"),
    (["--rate", "-1000"], "-1000"),
    (["--rate", "abc"], "abc"),
    (["--k1", "0"], "0"),
    (["--k1", "-5"], "-5"),
    (["--k1", "x"], "x"),
    (["--k1", "1,2"], "--k1 has 2 entries"),
    (["--k2", "nan"], "nan"),
    (["--k2", "1,,2"], "1,,2"),
    (["--seed", "-1"], "-1"),
    (["--seed", "1.5"], "1.5"),
    (["--controller", "lqr"], "lqr"),
    (["--controller", "nosuchmodule:X"], "nosuchmodule"),
    (["--controller", "flatloops:nothing"], "nothing"),
    (["--controller", ":X"], ":X"),
    (["--controller", ""], "empty"),
    (["--scenario", "wind"], "wind"),
    (["--scenario", "nominal+nominal"], "'nominal' twice"),
    (["--scenario", "noise++mismatch"], "noise++mismatch"),
    (["--scenario", "noise,mismatch"], "compose scenarios with '+' ('noise+mismatch')"),
    (["--scenario", ""], "no scenario given"),
    (["--scenario", "slow", "--rate", "5000"], "--rate 5000"),
    (["--scenario", "mismatch+mismatch"], "'mismatch' twice"),
    (["--out", ""], "--out"),
    (["--json", ""], "--json"),
    (["--out", "x.rrd", "--json", "x.rrd"], "x.rrd"),
    (["--out", "x.json"], "x.json"),
    (["--out", "/proc/x.rrd"], "/proc"),
    (["--json", "/proc/x.json"], "/proc"),
    (["--out", "runs"], "'runs' is a folder"),
    (["--no-record", "--out", "x.rrd"], "--no-record"),
    (["--check", "--duration", "2"], "no CI thresholds"),
    (["--check", "--controller", "pd", "--scenario", "nominal", "--duration", "2"], "no CI thresholds"),
    (["--bogus"], "--bogus"),
]
SYSTEMS = ["arm", "auv", "ur5", "panda"]

OTHER_CASES = [  # (whole command line, the text the message must contain)
    (["arm"], "--traj is required"),
    (["arm", "--traj", "9"], "--traj 9"),
    (["arm", "--traj", "0"], "--traj 0"),
    (["arm", "--traj", "x"], "'x'"),
    (["arm", "--traj", "3.5"], "'3.5'"),
    (["auv", "--traj", "-1"], "--traj -1"),
    (["robot", "--traj", "3"], "'robot'"),
    (["--bogus"], "--bogus"),
    (["suite", "--systems", "boat"], "boat"),
    (["suite", "--systems", "arm,arm"], "'arm' twice"),
    (["suite", "--systems", ""], "no system given"),
    (["suite", "--systems", "arm,"], "arm,"),
    (["suite", "--controllers", "lqr"], "lqr"),
    (["suite", "--controllers", "pd,pd"], "'pd' twice"),
    (["suite", "--controllers", ","], "no controller given"),
    (["suite", "--controllers", "nosuch:X"], "nosuch"),
    (["suite", "--scenarios", "wind"], "wind"),
    (["suite", "--scenarios", "nominal,nominal"], "'nominal' twice"),
    (["suite", "--scenarios", "nominal+"], "nominal+"),
    (["suite", "--scenarios", "+noise"], "+noise"),
    (["suite", "--scenarios", "noise+noise"], "'noise' twice"),
    (["suite", "--scenarios", "mismatch+wind"], "wind"),
    (["suite", "--trajs", "1-"], "1-"),
    (["suite", "--trajs", "-3"], "-3"),
    (["suite", "--trajs", "3,3"], "trajectory 3 twice"),
    (["suite", "--trajs", "1-4,3-6"], "trajectory 3 twice"),
    (["suite", "--trajs", "0-3"], "0-3"),
    (["suite", "--trajs", "5-2"], "5-2"),
    (["suite", "--trajs", "9"], "9"),
    (["suite", "--trajs", "a"], "'a'"),
    (["suite", "--trajs", ""], "''"),
    (["suite", "--seeds", "0"], "0"),
    (["suite", "--seeds", "x"], "x"),
    (["suite", "--jobs", "0"], "0"),
    (["suite", "--jobs", "-2"], "-2"),
    (["suite", "--duration", "0"], "0"),
    (["suite", "--duration", "1e9"], "1e+09 s"),
    (["suite", "--duration", "nan"], "nan"),
    (["suite", "--out", ""], "--out"),
    (["suite", "--out", "/proc/suite"], "/proc"),
    (["suite", "--out", "done", "--systems", "arm", "--trajs", "3", "--scenarios", "nominal",
      "--controllers", "flatness", "--duration", "1"], "--resume"),
    (["suite", "--out", "done", "--resume", "--systems", "arm", "--trajs", "3", "--scenarios", "nominal",
      "--controllers", "flatness", "--duration", "2"], "duration = 2.0"),
    (["suite", "--out", "done", "--resume", "--systems", "arm", "--trajs", "3", "--scenarios", "nominal",
      "--controllers", "flatness"], "each system's default"),
    (["suite", "--out", "torn-middle", "--resume", "--systems", "arm", "--trajs", "3", "--scenarios",
      "nominal", "--controllers", "flatness", "--duration", "1"], "line 2"),
    (["suite", "--out", "not-results", "--resume", "--systems", "arm", "--trajs", "3", "--scenarios",
      "nominal", "--controllers", "flatness", "--duration", "1"], "line 1"),
    (["suite", "--out", "wrong-shape", "--resume", "--systems", "arm", "--trajs", "3", "--scenarios",
      "nominal", "--controllers", "flatness", "--duration", "1"], "'system'"),
    (["suite", "--out", "no-manifest", "--resume", "--systems", "arm", "--trajs", "3", "--scenarios",
      "nominal", "--controllers", "flatness", "--duration", "1"], "suite.json"),
    (["perf", "--duration", "1e-6"], "1e-06"),
    (["perf", "--duration", "0"], "0"),
    (["perf", "--duration", "1e9"], "1e+09 s"),
    (["perf", "--repeat", "0"], "0"),
    (["perf", "--repeat", "x"], "x"),
    (["perf", "--systems", "boat"], "boat"),
    (["perf", "--systems", "arm,arm"], "'arm' twice"),
    (["table", "--systems", "boat"], "boat"),
    (["table", "--systems", "auv,auv"], "'auv' twice"),
    (["table", "--systems", ""], "no system given"),
    (["plot", "--out", "runs"], "'runs' is a folder"),
    (["plot", "--out", "/proc/x.png"], "/proc"),
    (["plot", "--out", ""], "--out"),
    (["plot", "--out", "afile/x.png"], "afile"),
    (["check-controller", "lqr"], "lqr"),
    (["check-controller", "nosuch:X"], "nosuch"),
    (["check-controller", "pd", "--systems", "boat"], "boat"),
    (["check-controller"], "CONTROLLER"),
]

CASES = [([system, "--traj", "3", *argv], text) for system in SYSTEMS for argv, text in SYSTEM_CASES]
CASES += OTHER_CASES


def test_the_table_is_large_and_has_no_repeats():
    assert len(CASES) >= 150
    assert len({tuple(argv) for argv, _ in CASES}) == len(CASES)


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """A folder with a finished suite, damaged results files and a previous run."""
    root = tmp_path_factory.mktemp("template")
    assert main(["suite", "--systems", "arm", "--trajs", "3", "--scenarios", "nominal", "--controllers",
                 "flatness,pd", "--duration", "1", "--jobs", "1", "--out", str(root / "done")]) == 0
    rows = (root / "done" / "results.jsonl").read_text().splitlines(keepends=True)
    manifest = (root / "done" / "suite.json").read_text()
    for name, text in {"torn-middle": rows[0] + rows[1][:30] + "\n" + rows[0],
                       "not-results": "this is a CSV, not results\n",
                       "wrong-shape": json.dumps({"a": 1}) + "\n",
                       "no-manifest": "".join(rows)}.items():
        (root / name).mkdir()
        (root / name / "results.jsonl").write_text(text)
        if name != "no-manifest":
            (root / name / "suite.json").write_text(manifest)
    (root / "runs").mkdir()
    (root / "runs" / "arm-traj3.json").write_text('{"previous": "run"}\n')
    (root / "afile").write_text("not a folder")
    return root


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("argv, text", CASES, ids=[" ".join(a) or "''" for a, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_touches_nothing(template, tmp_path, capsys, monkeypatch,
                                                          argv, text):
    folder = tmp_path / "w"
    shutil.copytree(template, folder)
    monkeypatch.chdir(folder)
    before = _snapshot(folder)
    code = main(list(argv))
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("bench: error: ") and "Traceback" not in err
    assert text in lines[0], lines[0]
    assert _snapshot(folder) == before
    assert not [p for p in folder.rglob(".*") if p.is_file()]  # no temporary file either
    assert os.getcwd() == str(folder)
