"""The paper's figures (python -m bench figures): the page regenerated equal to the committed one,
each figure's lines the run's own arrays, and the command writing its 16 PNGs and a page whose
links resolve."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from bench import figures
from conftest import run_bench

pytest.importorskip("matplotlib")
ROOT = Path(__file__).parent.parent


def test_the_figures_page_is_what_the_runs_give_now():
    page = ROOT / "docs" / "figures.md"
    made = figures.page(figures.runs(), ROOT / "results" / "figures", page)
    assert made == page.read_text(), "docs/figures.md is stale: python -m bench figures"
    # the page names the paper's 16 figures, in order, and each image is committed
    assert re.findall(r"^## Figure (\d+)", made, re.M) == [str(n) for n in range(3, 19)]
    for link in re.findall(r"\]\((\.\./results/figures/[^)]+)\)", made):
        assert (page.parent / link).is_file(), link


@pytest.mark.parametrize("system", ["arm", "auv"])
def test_a_figure_draws_the_runs_own_arrays(system):
    """Every line of the figure is the run's: states against setpoints (x46 against the virtual
    control x46*), the inputs, V (arm) or the xy path (AUV); the error numbers under it are the
    rms of those arrays over the steady part."""
    from flatloops.runner.case import run_case

    run = run_case(system, 3, 4.0 if system == "arm" else 16.0).run  # into the steady part
    figure = figures.Figure(5, system, 3, "flatness", run)
    fig = figures.draw(figure)
    try:
        s = figures._strided(run)
        axes = fig.axes
        assert len(axes) == 6 + 3 + 1
        setpoints = np.hstack([run.x13_ref, run.x46_star])[s]
        states = np.hstack([run.x13, run.x46])[s]
        for i in range(6):
            red, blue = axes[i].get_lines()[:2]
            np.testing.assert_array_equal(red.get_xdata(), run.t[s])
            np.testing.assert_array_equal(red.get_ydata(), setpoints[:, i])
            np.testing.assert_array_equal(blue.get_ydata(), states[:, i])
        for i in range(3):
            np.testing.assert_array_equal(axes[6 + i].get_lines()[0].get_ydata(), run.u[s, i])
        last = axes[-1].get_lines()
        if system == "arm":
            np.testing.assert_array_equal(last[0].get_ydata(), run.lyapunov[s])
        else:
            np.testing.assert_array_equal(last[0].get_xdata(), run.x13_ref[s, 0])
            np.testing.assert_array_equal(last[1].get_ydata(), run.x13[s, 1])
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    # the paragraph's first figure: x1's rms over the steady part, to its two digits
    steady = run.t >= 3.0 if system == "arm" else run.t >= 15.0
    numbers = figures._numbers(figure)
    assert steady.any()
    assert f"x1 {np.sqrt(np.mean(run.e13[steady, 0] ** 2)):.2g} " in numbers
    assert f"u1 {np.abs(run.u[:, 0]).max():.3g} " in numbers


def test_the_command_writes_sixteen_pngs_and_a_page_whose_links_resolve(tmp_path):
    from PIL import Image

    proc = run_bench("figures", "--duration", "0.5", "--out", "pictures", "--page", "site/paper.md",
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    pngs = sorted((tmp_path / "pictures").glob("paper-fig*.png"))
    assert [p.name[:11] for p in pngs] == [f"paper-fig{n:02d}" for n in range(3, 19)]
    for png in pngs:
        with Image.open(png) as image:
            assert image.size == (960, 576)
    page = (tmp_path / "site" / "paper.md").read_text()
    links = re.findall(r"\]\(([^)]+\.png)\)", page)
    assert len(links) == 16 and all((tmp_path / "site" / link).is_file() for link in links)


def test_bad_input_is_one_line(tmp_path):
    proc = run_bench("figures", "--controller", "nope", cwd=tmp_path)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "nope" in proc.stderr
