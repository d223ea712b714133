"""Diffused plans (and the corpus's errands) as reference motions: what the skill controller is
evaluated on and trained on.

Evaluation plans (`source plans`) alternate a training caption and a held-out paraphrase of each
clip and start wherever the planner puts frame 0. Training plans use training captions only, start
from the standing pose (as the node's first plan does) and half of them walk to a waypoint drawn
uniformly in a square around the start (the paper's waypoint task). Errands are the corpus's walks
that start and stop standing (planners.errands): what waypoint plans are trained to look like.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from insactor.controller.reference import ReferenceMotion, reference_from_states
from insactor.datasets.deepmimic import clip_states, import_clip
from insactor.planners.corpus import WALKER_CLIPS, CorpusConfig, load_captions
from insactor.planners.errands import draw_errand
from insactor.planners.sampler import Planner, PlanRequest, SamplerConfig
from insactor.robot import RobotConfig
from insactor.sim.model import model_index
from insactor.sim.standing import standing_state
from insactor.sim.state import StateLayout

WAYPOINT_SQUARE_M = 6.0


def caption_texts(clips: list[str], count: int, heldout: bool) -> list[str]:
    """`count` captions cycling over `clips`; with `heldout`, every other one a held-out paraphrase."""
    captions, _ = load_captions()
    texts = []
    for k in range(count):
        if heldout:
            clip = clips[(k // 2) % len(clips)]
            pool = captions[clip].train if k % 2 == 0 else captions[clip].heldout
            texts.append(pool[(k // (2 * len(clips))) % len(pool)])
        else:
            pool = captions[training_caption_clips(clips, count)[k]].train
            texts.append(pool[(k // len(clips)) % len(pool)])
    return texts


def training_caption_clips(clips: list[str], count: int) -> list[str]:
    """The clip whose training caption each of `count` training plans is drawn from."""
    return [clips[k % len(clips)] for k in range(count)]


def evaluation_plans(robot: RobotConfig, model: mujoco.MjModel, clips: list[str], count: int, seed: int,
                     planner_path: Path | None) -> list[ReferenceMotion]:
    """`count` plans of training captions and held-out paraphrases, no waypoint, no history."""
    planner = Planner(planner_path)
    refs = []
    for k, text in enumerate(caption_texts(clips, count, heldout=True)):
        plan = planner.plan(PlanRequest(text=text, seed=seed + k))
        refs.append(reference_from_states(f"plan:{text}", plan.states, robot, model=model))
    return refs


def training_plans(robot: RobotConfig, model: mujoco.MjModel, clips: list[str], count: int, seed: int,
                   planner_path: Path | None = None, root_from_feet: bool = True) -> list[ReferenceMotion]:
    """`count` plans of training captions from the standing pose; every other one to a waypoint;
    their root path rebuilt from the standing feet, or with `root_from_feet=False` from the root's velocity."""
    planner = Planner(planner_path, sampler=SamplerConfig(root_from_feet=root_from_feet))
    start = standing_state(robot, model)[None]
    rng = np.random.default_rng(seed)
    refs = []
    for k, text in enumerate(caption_texts(clips, count, heldout=False)):
        goal = rng.uniform(-WAYPOINT_SQUARE_M / 2, WAYPOINT_SQUARE_M / 2, size=2)
        waypoints = (tuple(float(v) for v in goal),) if k % 2 else ()
        plan = planner.plan(PlanRequest(text=text, waypoints_xy=waypoints, history=start, seed=seed + k))
        refs.append(reference_from_states(f"plan:{text}", plan.states, robot, model=model))
    return refs


def training_errands(robot: RobotConfig, model: mujoco.MjModel, count: int, seed: int) -> list[ReferenceMotion]:
    """`count` errands drawn as the planner's corpus draws them, from the standing pose."""
    cfg = CorpusConfig()
    walkers = {n: np.asarray(clip_states(import_clip(n, robot), robot), dtype=float) for n in WALKER_CLIPS}
    standing = standing_state(robot, model)
    layout = model_index(model, robot).layout.state
    rng = np.random.default_rng([seed, 2])
    refs = []
    for k in range(count):
        errand = draw_errand(walkers, standing, layout, cfg.plan_frames, robot.control_hz, cfg.errands, rng)
        refs.append(reference_from_states(f"errand:{k}:" + "+".join(errand.order), errand.states, robot, model=model))
    return refs
