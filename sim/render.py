"""Offscreen rendering of MuJoCo worlds to an MP4 file (EGL or OSMesa; imageio-ffmpeg encodes).

A video shows one world or several side by side (panes of equal size, left to right), each
filmed through its own tracking camera.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from insactor.errors import UserError

HEADLESS_GL_HELP = (
    "offscreen rendering needs EGL or OSMesa: on Debian/Ubuntu `apt-get install libegl1 libegl-mesa0 "
    "libgl1-mesa-dri` (EGL, the default without a display) or `apt-get install libosmesa6` with MUJOCO_GL=osmesa"
)


class VideoWriter:
    """Renders each world's tracking camera each `capture` and writes an H.264 MP4 at `fps`: one
    model, or several side by side (each pane `width` x `height`)."""

    def __init__(self, model: mujoco.MjModel | Sequence[mujoco.MjModel], path: Path, fps: float, width: int = 640,
                 height: int = 360, camera: str = "track"):
        try:
            import imageio_ffmpeg
        except ImportError:
            raise UserError("--render needs imageio-ffmpeg: pip install 'insactor[render]'") from None
        if path.suffix.lower() != ".mp4":
            raise UserError(f"--render {path}: the file name must end in .mp4")
        if not path.parent.exists():
            raise UserError(f"--render {path}: folder {str(path.parent)!r} does not exist")
        models = [model] if isinstance(model, mujoco.MjModel) else list(model)
        self.renderers: list[mujoco.Renderer] = []
        try:
            for m in models:
                self.renderers.append(mujoco.Renderer(m, height, width))
        except Exception as exc:  # MuJoCo raises several types when no GL context can be made
            for r in self.renderers:
                r.close()
            raise UserError(f"cannot render ({type(exc).__name__}: {exc}); {HEADLESS_GL_HELP}") from None
        self.camera = camera
        self.path = path
        self.frames = 0
        self._writer = imageio_ffmpeg.write_frames(
            str(path), (width * len(models), height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=8,
            output_params=["-loglevel", "error"],
        )
        self._writer.send(None)

    def image(self, *datas: mujoco.MjData) -> np.ndarray:
        """The current frame (height, width x panes, 3) of each pane's data, left to right."""
        if len(datas) != len(self.renderers):
            raise ValueError(f"{len(self.renderers)} panes, got {len(datas)} data")
        panes = []
        for renderer, data in zip(self.renderers, datas):
            renderer.update_scene(data, camera=self.camera)
            panes.append(renderer.render())
        return np.concatenate(panes, axis=1)

    def capture(self, *datas: mujoco.MjData) -> None:
        """Render the current frame (one data per pane) and append it to the video."""
        self._writer.send(np.ascontiguousarray(self.image(*datas)).tobytes())
        self.frames += 1

    def close(self) -> None:
        """Finish the MP4 file."""
        self._writer.close()
        for renderer in self.renderers:
            renderer.close()
