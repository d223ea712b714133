"""insactor: instruction-driven physics-based humanoid control (InsActor) for MuJoCo and servo humanoids.

Importing insactor picks MuJoCo's offscreen GL backend when there is no display (EGL unless
MUJOCO_GL is already set), before any module loads mujoco's rendering.
"""

import os as _os

if not _os.environ.get("DISPLAY") and not _os.environ.get("WAYLAND_DISPLAY"):
    _os.environ.setdefault("MUJOCO_GL", "egl")
