"""Errands: walks that start standing, follow walker clips (forward and turns) and stop standing.

The waypoint task asks a plan to get to a spot a few metres away and stay there. The clips only
walk on (a 6.5 s walk window ends 5-7 m ahead), so without these windows a plan that must end
near its start has nothing to imitate. Each errand:

- holds the standing pose (`sim.standing`) for a moment;
- speeds up from `min_speed` to the clip's pace over `ramp_frames`, cross-fading from the pose;
- walks a random chain of walker clips, ending `walk_seconds` of clip time after it started;
- slows down over the same ramp and cross-fades back into the standing pose, held to the end.

Slowing is a time warp of the clip (the feet stay planted; velocities scale with the pace), so
only the two cross-fades move a foot that the clip does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insactor.planners import motion
from insactor.sim.state import StateLayout


@dataclass(frozen=True)
class ErrandConfig:
    """How errands are drawn; part of the corpus config (and so of its hash)."""

    count: int = 960
    start_hold_frames: tuple[int, int] = (1, 30)
    walk_seconds: tuple[float, float] = (1.0, 4.5)
    ramp_frames: int = 24
    blend_frames: int = 10
    min_speed: float = 0.2
    settle_frames: int = 15


def shortest_window_frames(cfg: ErrandConfig) -> int:
    """The fewest plan frames that hold an errand: the longest standing start, a walk that only
    speeds up and slows down, the cross-fade and the standing end."""
    return cfg.start_hold_frames[1] + 2 * cfg.ramp_frames + cfg.blend_frames + cfg.settle_frames


@dataclass(frozen=True)
class Errand:
    """One errand window (plan_frames, dim), canonical, and the walker clips it follows in order."""

    states: np.ndarray
    order: tuple[str, ...]


def pace_times(source_frames: int, ramp_frames: int, min_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """Fractional source frames and rates of a play-through that speeds up from `min_speed` to 1
    over `ramp_frames` output frames and slows down the same way to end on the last source frame."""
    end = float(source_frames - 1)
    brake_frames = 0.5 * ramp_frames * (1.0 + min_speed)
    times, rates = [0.0], []
    while True:
        k, t = len(times), times[-1]
        rate = float(np.clip(min(k / ramp_frames, (end - t) / brake_frames), min_speed, 1.0))
        rates.append(rate)
        if t + rate >= end:
            times.append(end)
            rates.append(min_speed)
            return np.array(times), np.array(rates)
        times.append(t + rate)


def draw_errand(
    clips: dict[str, np.ndarray], standing: np.ndarray, layout: StateLayout, plan_frames: int, fps: float,
    cfg: ErrandConfig, rng: np.random.Generator,
) -> Errand:
    """One errand from looping walker `clips` (name -> states at `fps`) and the `standing` state;
    the walk is shortened where needed so that the window ends with `settle_frames` of standing."""
    names = sorted(clips)
    hold = int(rng.integers(cfg.start_hold_frames[0], cfg.start_hold_frames[1] + 1))
    walk_frames = int(round(rng.uniform(*cfg.walk_seconds) * fps))
    times, rates = pace_times(walk_frames, cfg.ramp_frames, cfg.min_speed)
    while walk_frames > cfg.ramp_frames and hold + len(times) + cfg.blend_frames + cfg.settle_frames > plan_frames:
        walk_frames -= 5
        times, rates = pace_times(walk_frames, cfg.ramp_frames, cfg.min_speed)
    order: list[str] = []
    walk = None
    while walk is None or len(walk) < walk_frames:
        name = names[int(rng.integers(len(names)))]
        cycles = int(rng.integers(1, 3))
        part = motion.loop_to_length(clips[name], layout, cycles * len(clips[name]))
        walk = part if walk is None else motion.append_aligned(walk, part, layout, cfg.blend_frames)
        if not order or order[-1] != name:
            order.append(name)
    paced = motion.resample(walk[:walk_frames], layout, times, rates)
    still = np.repeat(standing[None], plan_frames, axis=0)
    seq = motion.append_aligned(still[: hold + cfg.blend_frames], paced, layout, cfg.blend_frames)
    seq = motion.append_aligned(seq, still, layout, cfg.blend_frames)[:plan_frames]
    return Errand(motion.continuous_quats(motion.canonicalise(seq, layout), layout), tuple(order))
