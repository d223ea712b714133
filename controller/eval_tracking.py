"""`insactor eval tracking`: run a skill model in MuJoCo on reference windows and score it.

An episode resets the sim onto a reference frame and lets the skill controller follow the next
`ticks` frames. Scores: fall (relative to the reference: pelvis 0.3 m below the reference's, or
torso up axis 1 rad off the reference torso's; see reference.fell_off_reference), success (no fall
and mean world body-position error < 0.5 m at every tick), MPJPE (body positions relative to the
root, each in its own heading frame, mean over bodies and ticks), and at the end of the episode the
root's world position error and heading error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from insactor.controller.reference import ReferenceMotion, TargetParts, fell_off_reference
from insactor.controller.skill_features import PlanTargets, body_pos_heading, heading, world_features
from insactor.controller.skill_model import SkillModel
from insactor.sim.perturb import perturbation_for
from insactor.sim.standing import size_scale
from insactor.sim.world import World

SUCCESS_ERROR_M = 0.5
"""An episode succeeds when the bodies' mean error never passes this (the character's metres; times
`sim.standing.size_scale` for another robot)."""
EPISODE_S = 196 / 30
"""An episode lasts one plan: 196 frames at the planner's 30 frames a second."""


@dataclass(frozen=True)
class EpisodeResult:
    """Scores of one tracking episode."""

    reference: str
    start_frame: int
    ticks: int
    fell: bool
    fell_at_s: float | None
    success: bool
    mpjpe_mm: float
    max_mean_error_m: float
    root_error_m: float
    heading_error_deg: float


def track(world: World, model: SkillModel, ref: ReferenceMotion, frames: PlanTargets, start: int, ticks: int) -> EpisodeResult:
    """Follow `ref` (its frames ready as `frames`) from frame `start` for `ticks` control ticks with the skill model."""
    parts = frames.parts
    world.reset_to_qpos(ref.qpos[start], ref.qvel[start])
    fell_at_s = None
    local_errors, mean_errors = [], []
    targets = ref.qpos[start, world.layout.hinge_qpos]
    for k in range(ticks):
        frame = start + k + 1
        qpos = world.data.qpos
        cur = world_features(world)
        tgt = frames.features(frame, qpos[:2], heading(qpos))
        targets = model.limit(model.act(cur[None], tgt[None])[0], targets)
        world.step(targets)
        if fell_at_s is None and fell_off_reference(world, ref, frame):
            fell_at_s = world.robot.seconds_of(k + 1)
        local = body_pos_heading(world.data.qpos, world.data.xpos[world.index.body_ids])
        local_errors.append(np.linalg.norm((local - local[0]) - (parts.body_pos[frame] - parts.body_pos[frame][0]), axis=-1).mean())
        mean_errors.append(np.linalg.norm(world.data.xpos[world.index.body_ids] - ref.world_body_pos[frame], axis=-1).mean())
    end = start + ticks
    fell = fell_at_s is not None
    yaw_error = heading(world.data.qpos) - parts.yaw[end]
    return EpisodeResult(
        reference=ref.name, start_frame=start, ticks=ticks, fell=fell, fell_at_s=fell_at_s,
        success=bool(not fell and max(mean_errors) < SUCCESS_ERROR_M * size_scale(world.robot)),
        mpjpe_mm=float(np.mean(local_errors) * 1000.0), max_mean_error_m=float(max(mean_errors)),
        root_error_m=float(np.linalg.norm(world.data.qpos[:2] - parts.xy[end])),
        heading_error_deg=float(np.degrees(abs((yaw_error + np.pi) % (2 * np.pi) - np.pi))),
    )


def evaluate(world: World, model: SkillModel, refs: list[ReferenceMotion], episodes: int, seed: int,
             episode_ticks: int | None = None) -> list[EpisodeResult]:
    """`episodes` episodes, cycling through `refs`, each from a seeded random start frame, each
    `episode_ticks` long (default: EPISODE_S at the robot's control rate)."""
    episode_ticks = episode_ticks if episode_ticks is not None else world.robot.ticks_in(EPISODE_S)
    rng = np.random.default_rng(seed)
    frames = [PlanTargets(TargetParts.of(r, world.layout)) for r in refs]
    results = []
    for e in range(episodes):
        i = e % len(refs)
        ref = refs[i]
        ticks = min(episode_ticks, ref.frames - 1)
        start = int(rng.integers(0, ref.frames - 1 - ticks + 1))
        results.append(track(world, model, ref, frames[i], start, ticks))
    return results


def _median_time_to_fall_s(results: list[EpisodeResult]) -> float | None:
    """Median over episodes of the time to fall, an episode that stayed up counting as never;
    None when that median is never (half or more stayed up), so the JSON stays standard."""
    median = float(np.median([r.fell_at_s if r.fell else np.inf for r in results]))
    return median if np.isfinite(median) else None


def summarize(results: list[EpisodeResult], **context) -> dict:
    """The JSON summary of a set of episodes."""
    return {
        "episodes": len(results),
        "success_rate": float(np.mean([r.success for r in results])),
        "fall_rate": float(np.mean([r.fell for r in results])),
        "mpjpe_mm": float(np.mean([r.mpjpe_mm for r in results])),
        "root_error_m": float(np.mean([r.root_error_m for r in results])),
        "heading_error_deg": float(np.mean([r.heading_error_deg for r in results])),
        "median_time_to_fall_s": _median_time_to_fall_s(results),
        **context,
        "per_episode": [asdict(r) for r in results],
    }


def make_world(robot, perturb: bool, seed: int) -> World:
    """The evaluation world, with the paper's thrown boxes (scaled to the robot) when `perturb`."""
    return World(robot, perturbation_for(robot) if perturb else None, seed=seed)
