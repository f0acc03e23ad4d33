r"""Pictures of a plant: MuJoCo's offscreen renderer, a camera that frames the system, and the
reference drawn as a marker (the arm's reference tool point, the vehicle's reference position).

:class:`PlantRenderer` draws one frame of a plant's current state (what the Gymnasium
environments' ``render_mode="rgb_array"`` returns); :func:`write_video` draws a finished run,
sample by sample at ``fps``, into an MP4 (with ``imageio-ffmpeg``, the ``video`` extra: FFmpeg in
a wheel) or, without it, into a folder of PNG frames.

Rendering needs an OpenGL context: on a machine without a display, set ``MUJOCO_GL=egl`` (Mesa's
EGL, what ``.ci/run`` installs) before MuJoCo is imported; ``python -m bench ... --video`` sets
it itself when there is no display.
"""

from __future__ import annotations

import os
import shutil
import struct
import zlib
from pathlib import Path

import mujoco
import numpy as np

from flatloops.errors import InvalidParameter
from flatloops.plants.base import MujocoPlant
from flatloops.plants.serial import SerialArmPlant
from flatloops.util.interrupts import deferred_interrupt
from flatloops.util.io import temporary_path

#: the reference marker: radius [m] and colour (RGBA)
MARKER_RADIUS, MARKER_RGBA = 0.03, (1.0, 0.45, 0.1, 0.9)
#: a manipulator drawn as its chain: capsule radius [m] and colour
CHAIN_RADIUS, CHAIN_RGBA = 0.035, (0.25, 0.45, 0.8, 1.0)
#: how far the camera stands from a vehicle it follows [m]
VEHICLE_DISTANCE = 3.5


class PlantRenderer:
    """Frames of ``plant`` (RGB, ``height`` x ``width`` pixels).

    A manipulator is seen from a fixed camera framing its whole reach (MuJoCo's model extent);
    a vehicle from a camera that follows it, from above the water (the ROV's world is NED, its
    z axis down, so its camera looks from negative z).
    """

    def __init__(self, plant: MujocoPlant, width: int = 480, height: int = 360):
        for name, value in (("width", width), ("height", height)):
            if not (isinstance(value, (int, np.integer)) and 16 <= value <= 4096):
                raise InvalidParameter(f"the frame {name} must be a whole number of pixels in 16-4096, "
                                       f"got {value!r}")
        model = plant.model
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, int(width))
        model.vis.global_.offheight = max(model.vis.global_.offheight, int(height))
        model.vis.headlight.ambient[:] = 0.35  # visual only: the physics does not read it
        model.vis.headlight.diffuse[:] = 0.75
        self.plant, self.width, self.height = plant, int(width), int(height)
        self._renderer = mujoco.Renderer(model, int(height), int(width))
        self._follows = not isinstance(plant, SerialArmPlant)
        #: a manipulator whose model has no geometry (UR5 and Panda, built for their dynamics) is
        #: drawn as its kinematic chain, the polyline the recordings show, in capsules
        self._chain = isinstance(plant, SerialArmPlant) and model.ngeom == 0
        camera = self.camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        if self._follows:
            camera.azimuth, camera.distance = 90.0, VEHICLE_DISTANCE
            camera.elevation = 50.0 if getattr(plant, "world_down", False) else -50.0  # from above the water
        else:
            chain = plant.draw(plant.measure()[0][None])[0][0]
            reach = float(np.linalg.norm(np.diff(chain, axis=0), axis=1).sum())
            planar = bool(np.ptp(chain[:, 2]) < 1e-9)
            camera.lookat[:] = chain[0] + np.array([0.0, 0.0, 0.0 if planar else 0.4 * reach])
            camera.azimuth, camera.elevation = 135.0, -65.0 if planar else -25.0
            camera.distance = 1.8 * reach

    def frame(self, reference_point: np.ndarray | None = None) -> np.ndarray:
        """The plant's current state as an image, shape (height, width, 3), uint8; with the
        reference's point [m, world frame] marked if given."""
        plant = self.plant
        x13 = plant.measure()[0] if (self._follows or self._chain) else None
        if self._follows:
            self.camera.lookat[:] = plant.draw(x13[None])[1][0]
        renderer = self._renderer
        renderer.update_scene(plant.data, camera=self.camera)
        scene = renderer.scene
        if self._chain:
            points = plant.draw(x13[None])[0][0]
            for a, b in zip(points[:-1], points[1:], strict=True):
                if np.linalg.norm(b - a) > 1e-6:
                    _add(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, CHAIN_RGBA, a, b, CHAIN_RADIUS)
        if reference_point is not None:
            _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, MARKER_RGBA, np.asarray(reference_point, float),
                 None, MARKER_RADIUS)
        return renderer.render()

    def reference_point(self, p: np.ndarray) -> np.ndarray:
        """Where the reference ``p`` (the flat output x13d) is drawn [m]: the arm's tool point
        at those joint angles, the vehicle's reference position."""
        return self.plant.draw(np.atleast_2d(p))[1][0]

    def close(self) -> None:
        self._renderer.close()


def _add(scene: mujoco.MjvScene, kind, rgba, a: np.ndarray, b: np.ndarray | None, radius: float) -> None:
    """One more geometry in ``scene``: a sphere at ``a``, or a capsule from ``a`` to ``b``."""
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.array([radius, 0.0, 0.0]), np.asarray(a, float), np.eye(3).ravel(),
                        np.array(rgba, np.float32))
    if b is not None:
        mujoco.mjv_connector(geom, kind, radius, np.asarray(a, float), np.asarray(b, float))
    scene.ngeom += 1


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """``rgb`` (height, width, 3; uint8) as a PNG file, written with the standard library."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    height, width, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(height))

    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data) & 0xFFFFFFFF
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    path = Path(path)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
                     + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))
    return path


def _encoder():
    """``imageio_ffmpeg`` (FFmpeg, its binary in the wheel) when installed, else None."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    return imageio_ffmpeg


def check_fps(fps: float) -> float:
    """``fps`` if it is a frame rate a video may have (1-240 per second), else InvalidParameter."""
    if not (np.isfinite(fps) and 1.0 <= fps <= 240.0):
        raise InvalidParameter(f"--fps must be in 1-240 frames per second, got {fps!r}")
    return float(fps)


def frame_indices(times: np.ndarray, fps: float) -> np.ndarray:
    """The samples a video at ``fps`` shows: the first sample at or after each frame time."""
    check_fps(fps)
    frames = np.arange(0.0, float(times[-1]) + 1e-12, 1.0 / fps)
    return np.unique(np.minimum(np.searchsorted(times, frames - 1e-12), len(times) - 1))


def write_video(plant: MujocoPlant, run, path: str | Path, fps: float = 30.0, width: int = 480,
                height: int = 360) -> Path:
    """Draw ``run`` (a :class:`~flatloops.runner.sim.Run` with its states, of ``plant``) at ``fps``
    into ``path``: an MP4 when the ``video`` extra is installed, else a folder of PNG frames at
    ``path`` without its suffix. Written under a temporary name and renamed when complete.
    Returns what was written."""
    if len(run.x13) == 0:
        raise InvalidParameter("the run kept no states to draw")
    path = Path(path)
    encoder = _encoder()
    target = path if encoder is not None else path.with_suffix("")
    renderer = PlantRenderer(plant, width, height)
    tmp = temporary_path(target)
    try:
        frames = (_draw(renderer, run, k) for k in frame_indices(run.t, fps))
        if encoder is not None:
            size = (renderer.width, renderer.height)
            writer = encoder.write_frames(str(tmp), size, fps=fps, codec="libx264",
                                          macro_block_size=1, ffmpeg_log_level="error",
                                          output_params=["-f", "mp4"])  # the temporary name ends .tmp
            writer.send(None)
            try:
                for image in frames:
                    writer.send(np.ascontiguousarray(image))
            finally:
                writer.close()
        else:
            tmp.mkdir()
            for i, image in enumerate(frames):
                write_png(tmp / f"frame{i:05d}.png", image)
        with deferred_interrupt():
            if target.is_dir():
                shutil.rmtree(target)
            os.replace(tmp, target)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise
    finally:
        renderer.close()
    return target


def _draw(renderer: PlantRenderer, run, k: int) -> np.ndarray:
    plant = renderer.plant
    plant.reset(run.x13[k], run.x46[k])
    mujoco.mj_forward(plant.model, plant.data)
    return renderer.frame(renderer.reference_point(run.x13_ref[k]))
