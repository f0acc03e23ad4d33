"""Command line of flatloops: ``python -m bench SYSTEM --traj N``, ``python -m bench perf``."""

import os as _os
import sys as _sys

# --video renders offscreen with MuJoCo, which picks its OpenGL backend when it is imported: on a
# machine without a display that is EGL (Mesa's, no X server), unless the user chose another.
if "--video" in _sys.argv and "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"
