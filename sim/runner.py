"""The simulation loop runner: steps MuJoCo at the control rate, headless or paced to the wall clock,
with optional box perturbation, MP4 rendering or the passive viewer, and a JSON summary."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

from insactor.errors import UserError
from insactor.robot import RobotConfig
from insactor.sim.pacing import DeadlineClock
from insactor.sim.perturb import perturbation_for
from insactor.sim.world import World


class TargetSource(Protocol):
    """Anything that gives PD targets per control tick: the clip baseline, later the skill controller."""

    name: str

    def targets(self, tick: int) -> np.ndarray: ...


@dataclass(frozen=True)
class RunOptions:
    """How to run: duration, pacing, seed, perturbation and outputs."""

    seconds: float = 10.0
    realtime: bool = False
    seed: int = 0
    perturb: bool = False
    render_path: Path | None = None
    viewer: bool = False

    def __post_init__(self) -> None:
        if not np.isfinite(self.seconds) or self.seconds <= 0:
            raise UserError(f"--seconds must be a positive number, got {self.seconds}")


@dataclass(frozen=True)
class RunSummary:
    """What happened in one run; `as_json()` is the machine-readable summary."""

    controller: str
    fell: bool
    fell_at_s: float | None
    final_root_xy: list[float]
    sim_seconds: float
    wall_seconds: float
    control_hz: float
    physics_substeps: int
    ticks: int
    missed_deadlines: int | None
    loop_late_us: dict[str, float] | None
    seed: int
    perturb: bool
    boxes_thrown: int
    render: str | None

    def as_json(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["realtime_factor"] = self.sim_seconds / self.wall_seconds if self.wall_seconds > 0 else None
        return out


def run(robot: RobotConfig, world: World, source: TargetSource, options: RunOptions, log=print,
        stop_requested: Callable[[], bool] | None = None) -> RunSummary:
    """Run `source` on `world` for `options.seconds`, or until `stop_requested()` (checked every
    tick) is true; the world must already be reset to its start."""
    ticks = robot.ticks_in(options.seconds)
    video = open_video(world, options, robot, log)
    viewer = open_viewer(world) if options.viewer else None
    clock = DeadlineClock(robot.control_dt_s) if options.realtime or viewer else None
    fell_at_s = None
    done = 0
    wall_start = time.perf_counter()
    try:
        for tick in range(ticks):
            if stop_requested is not None and stop_requested():
                break
            if clock is not None:
                clock.wait()
            world.step(source.targets(tick))
            if fell_at_s is None and world.fall_status().fallen:
                fell_at_s = float(world.data.time)
            done += 1
            if video is not None:
                video.capture(world.data)
            if viewer is not None:
                if not viewer.is_running():
                    break
                viewer.sync()
    finally:
        wall_s = time.perf_counter() - wall_start
        if video is not None:
            video.close()
        if viewer is not None:
            viewer.close()
    return RunSummary(
        controller=source.name,
        fell=fell_at_s is not None,
        fell_at_s=fell_at_s,
        final_root_xy=[float(v) for v in world.root_xy()],
        sim_seconds=float(world.data.time),
        wall_seconds=wall_s,
        control_hz=robot.control_hz,
        physics_substeps=robot.physics_substeps,
        ticks=done,
        missed_deadlines=clock.missed() if options.realtime and clock else None,
        loop_late_us=clock.lateness_percentiles_us() if options.realtime and clock else None,
        seed=options.seed,
        perturb=options.perturb,
        boxes_thrown=world.thrower.throws if world.thrower else 0,
        render=str(options.render_path) if video is not None else None,
    )


def make_world(robot: RobotConfig, options: RunOptions) -> World:
    """The world for a run: the robot, plus the thrown box with --perturb."""
    return World(robot, perturbation_for(robot) if options.perturb else None, seed=options.seed)


def open_video(world: World, options: RunOptions, robot: RobotConfig, log):
    """The offscreen video writer for --render (None without it, or with a warning when this machine cannot render)."""
    if options.render_path is None:
        return None
    from insactor.sim.render import VideoWriter

    try:
        return VideoWriter(world.model, options.render_path, fps=robot.control_hz)
    except UserError as exc:
        if "cannot render" not in str(exc):
            raise
        log(f"warning: {exc}; running without a video")
        return None


def open_viewer(world: World):
    """MuJoCo's passive viewer on the world (needs a display)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise UserError("--viewer needs a display (DISPLAY is not set); use --render FILE.mp4 for a video instead")
    import mujoco.viewer

    return mujoco.viewer.launch_passive(world.model, world.data)
