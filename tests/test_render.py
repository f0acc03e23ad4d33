"""Rendering: the environments' rgb_array frames and a run's video are real pictures of the plant
(not blank, changing with the state, the reference marked), and the PNG frames decode with an
independent reader (Pillow) to the pixels drawn."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import flatloops
from conftest import run_bench
from flatloops.envs.tracking import TrackingEnv
from flatloops.runner import render
from flatloops.systems import SYSTEMS


def _gl_works() -> str | None:
    code = ("import mujoco; m = mujoco.MjModel.from_xml_string('<mujoco/>'); "
            "mujoco.Renderer(m, 16, 16).render()")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    return None if proc.returncode == 0 else (proc.stderr.strip().splitlines() or ["?"])[-1]


_NO_GL = _gl_works()
pytestmark = pytest.mark.skipif(_NO_GL is not None, reason=f"no OpenGL context for MuJoCo: {_NO_GL}")


def _changed(a: np.ndarray, b: np.ndarray) -> int:
    return int((np.abs(a.astype(int) - b.astype(int)).sum(axis=2) > 0).sum())


@pytest.mark.parametrize("system", list(SYSTEMS.keys()))
def test_every_environment_draws_its_plant_and_the_frame_follows_the_state(system):
    env = gym.make(f"flatloops/{SYSTEMS.get(system).env_name}-v0", render_mode="rgb_array", trajectory=3,
                   width=160, height=120)
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8
    assert (first.reshape(-1, 3).max(axis=1) > 40).sum() > 50  # something lit is in the frame
    plant = env.unwrapped.case.plant
    x13, x46 = plant.measure()
    plant.reset(x13 + 0.3, x46)  # every coordinate moved: 0.3 rad or m (the headings too)
    mujoco.mj_forward(plant.model, plant.data)
    later = env.render()
    assert _changed(first, later) > 20
    plain = env.unwrapped._renderer.frame()  # the same state without the reference marker
    assert _changed(plain, later) > 0
    env.close()


def test_render_needs_the_mode_and_a_state():
    env = TrackingEnv("arm", 3)
    env.reset(seed=0)
    assert env.render() is None  # render_mode None
    env.close()
    with pytest.raises(flatloops.InvalidParameter, match="render_mode"):
        TrackingEnv("arm", 3, render_mode="human")
    env = TrackingEnv("arm", 3, render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        env.render()
    env.close()


def test_the_vector_environment_draws_each_copy_as_its_single_environment():
    vector = gym.make_vec("flatloops/Arm-v0", num_envs=2, vectorization_mode="vector_entry_point",
                          render_mode="rgb_array", trajectory=[3, 5], width=96, height=72)
    single = [TrackingEnv("arm", t, render_mode="rgb_array", width=96, height=72) for t in (3, 5)]
    vector.reset(seed=0)
    for env in single:
        env.reset(seed=0)
    for _ in range(50):
        vector.step(np.ones((2, 3)))
        for env in single:
            env.step(np.ones(3))
    frames = vector.render()
    assert len(frames) == 2 and _changed(frames[0], frames[1]) > 0
    for frame, env in zip(frames, single, strict=True):
        assert np.array_equal(frame, env.render())
    vector.close()


def test_a_run_becomes_an_mp4_and_without_the_encoder_a_folder_of_frames(tmp_path, monkeypatch):
    import imageio_ffmpeg
    from PIL import Image

    proc = run_bench("arm", "--traj", "3", "--duration", "0.5", "--no-record", "--video", "arm.mp4",
                     "--fps", "20", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    frames = imageio_ffmpeg.read_frames(str(tmp_path / "arm.mp4"))
    meta = next(frames)
    assert meta["size"] == (480, 360) and sum(1 for _ in frames) == 11  # 0, 0.05, ..., 0.5 s
    assert not list(tmp_path.glob(".*.tmp"))

    result = flatloops.runner.case.run_case("auv", 3, duration=0.3)
    monkeypatch.setattr(render, "_encoder", lambda: None)
    drawn = []
    original = render._draw
    monkeypatch.setattr(render, "_draw", lambda *a: drawn.append(original(*a)) or drawn[-1])
    folder = render.write_video(result.plant, result.run, tmp_path / "auv.mp4", fps=10, width=64, height=48)
    assert folder == tmp_path / "auv"
    pngs = sorted(folder.glob("frame*.png"))
    assert len(pngs) == len(drawn) == 4
    for png, image in zip(pngs, drawn, strict=True):
        assert np.array_equal(np.asarray(Image.open(png).convert("RGB")), image)
    assert _changed(drawn[0], drawn[-1]) > 0


@pytest.mark.parametrize("args, message", [(["--fps", "0"], "--fps"),
                                           (["--fps", "1000"], "--fps must be in 1-240"),
                                           (["--video", "afile/v.mp4"], "--video")])
def test_bad_video_options_are_one_line_and_exit_2(tmp_path, args, message):
    (tmp_path / "afile").write_text("not a folder")
    extra = args if "--video" in args else ["--video", "v.mp4", *args]
    proc = run_bench("arm", "--traj", "3", "--duration", "0.1", "--no-record", *extra, cwd=tmp_path)
    assert proc.returncode == 2 and message in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "v.mp4").exists()
