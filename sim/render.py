"""Offscreen rendering of a MuJoCo world to an MP4 file (EGL or OSMesa; imageio-ffmpeg encodes)."""

from __future__ import annotations

from pathlib import Path

import mujoco

from insactor.errors import UserError

HEADLESS_GL_HELP = (
    "offscreen rendering needs EGL or OSMesa: on Debian/Ubuntu `apt-get install libegl1 libegl-mesa0 "
    "libgl1-mesa-dri` (EGL, the default without a display) or `apt-get install libosmesa6` with MUJOCO_GL=osmesa"
)


class VideoWriter:
    """Renders the world's tracking camera each `capture` and writes an H.264 MP4 at `fps`."""

    def __init__(self, model: mujoco.MjModel, path: Path, fps: float, width: int = 640, height: int = 360,
                 camera: str = "track"):
        try:
            import imageio_ffmpeg
        except ImportError:
            raise UserError("--render needs imageio-ffmpeg: pip install 'insactor[render]'") from None
        if path.suffix.lower() != ".mp4":
            raise UserError(f"--render {path}: the file name must end in .mp4")
        if not path.parent.exists():
            raise UserError(f"--render {path}: folder {str(path.parent)!r} does not exist")
        try:
            self.renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # MuJoCo raises several types when no GL context can be made
            raise UserError(f"cannot render ({type(exc).__name__}: {exc}); {HEADLESS_GL_HELP}") from None
        self.camera = camera
        self.path = path
        self.frames = 0
        self._writer = imageio_ffmpeg.write_frames(
            str(path), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=8,
            output_params=["-loglevel", "error"],
        )
        self._writer.send(None)

    def capture(self, data: mujoco.MjData) -> None:
        """Render the current frame and append it to the video."""
        self.renderer.update_scene(data, camera=self.camera)
        self._writer.send(self.renderer.render().tobytes())
        self.frames += 1

    def close(self) -> None:
        """Finish the MP4 file."""
        self._writer.close()
        self.renderer.close()
