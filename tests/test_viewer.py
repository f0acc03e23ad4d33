"""The recordings really open: the Rerun viewer loads one and renders its layout to a PNG.

Needs a display server: CI installs Xvfb and Mesa (see .ci/run); without ``xvfb-run`` on the
machine the test is skipped.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import run_bench

RERUN = Path(sys.executable).with_name("rerun")


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs xvfb-run (installed by .ci/run)")
def test_the_viewer_opens_a_recording_and_draws_it(tmp_path):
    from PIL import Image

    assert run_bench("auv", "--traj", "5", "--duration", "20", cwd=tmp_path).returncode == 0
    shot = tmp_path / "shot.png"
    env = dict(os.environ, CI="true")
    proc = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", str(RERUN),
                           str(tmp_path / "runs" / "auv-traj5-d20s.rrd"), "--screenshot-to", str(shot),
                           "--window-size", "1600x1000"],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    image = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert image.shape[1] >= 1600
    assert image.std() > 10  # plots were drawn, not an empty window
