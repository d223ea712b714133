"""Diffused plans (and the corpus's errands) as reference motions: what the skill controller is
evaluated on and trained on.

Evaluation plans (`source plans`) alternate a training caption and a held-out paraphrase of each
clip and start wherever the planner puts frame 0. Training plans use training captions only, start
from the standing pose (as the node's first plan does) and half of them walk to a waypoint drawn
uniformly in a square around the start (the paper's waypoint task). Errands are the corpus's walks
that start and stop standing (planners.errands): what waypoint plans are trained to look like.
For a robot that is not the planner's character (a `[retarget]` table) every plan is planned for
the character (a training plan from its standing pose) and retargeted onto the robot
(planners/retarget.py) at its control rate; waypoints are drawn in the character's square, which
the retargeting scales.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from insactor.controller.reference import ReferenceMotion, reference_from_states
from insactor.datasets.deepmimic import clip_states, import_clip
from insactor.planners.corpus import WALKER_CLIPS, CorpusConfig, load_captions
from insactor.planners.errands import draw_errand
from insactor.planners.retarget import Retargeter
from insactor.planners.sampler import Planner, PlanRequest, SamplerConfig
from insactor.robot import RobotConfig
from insactor.sim.model import model_index
from insactor.sim.standing import standing_state
from insactor.sim.state import StateLayout

WAYPOINT_SQUARE_M = 6.0
"""The side of the square training plans' waypoints are drawn in (the character's metres)."""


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


class _RobotPlans:
    """The planner's plans as the robot's states: the character's own, or retargeted onto the robot."""

    def __init__(self, robot: RobotConfig, model: mujoco.MjModel, planner: Planner):
        self.robot = robot
        self.model = model
        self.planner = planner
        self.retargeter = Retargeter(robot, model) if robot.retarget is not None else None

    def standing(self) -> np.ndarray:
        """The planner's character's standing state (1, its state dim): the history of a plan from standing."""
        if self.retargeter is None:
            return standing_state(self.robot, self.model)[None]
        return self.retargeter.character_standing_state[None]

    def states(self, request: PlanRequest) -> np.ndarray:
        """The plan's states (T, robot state dim) at the robot's control rate (`request.history`:
        the character's states); a retargeted plan starts at the origin facing +x."""
        plan = self.planner.plan(request)
        if self.retargeter is None:
            return plan.states
        return self.retargeter.onto_robot(plan.states, plan.fps, np.zeros(2), 0.0, self.robot.control_hz).states


def _character_errands(character: RobotConfig, model: mujoco.MjModel, count: int, seed: int) -> list[tuple[str, np.ndarray]]:
    """`count` (name, states) errands of the planner's character (its compiled `model`), drawn as its corpus draws them."""
    cfg = CorpusConfig()
    walkers = {n: np.asarray(clip_states(import_clip(n, character), character), dtype=float) for n in WALKER_CLIPS}
    standing = standing_state(character, model)
    layout = model_index(model, character).layout.state
    rng = np.random.default_rng([seed, 2])
    errands = []
    for k in range(count):
        errand = draw_errand(walkers, standing, layout, cfg.plan_frames, character.control_hz, cfg.errands, rng)
        errands.append((f"errand:{k}:" + "+".join(errand.order), errand.states))
    return errands


def evaluation_plans(robot: RobotConfig, model: mujoco.MjModel, clips: list[str], count: int, seed: int,
                     planner_path: Path | None) -> list[ReferenceMotion]:
    """`count` plans of training captions and held-out paraphrases, no waypoint, no history."""
    plans = _RobotPlans(robot, model, Planner(planner_path))
    refs = []
    for k, text in enumerate(caption_texts(clips, count, heldout=True)):
        refs.append(reference_from_states(f"plan:{text}", plans.states(PlanRequest(text=text, seed=seed + k)), robot, model=model))
    return refs


def training_plans(robot: RobotConfig, model: mujoco.MjModel, clips: list[str], count: int, seed: int,
                   planner_path: Path | None = None, root_from_feet: bool = True) -> list[ReferenceMotion]:
    """`count` plans of training captions from the standing pose; every other one to a waypoint;
    their root path rebuilt from the standing feet, or with `root_from_feet=False` from the root's velocity."""
    plans = _RobotPlans(robot, model, Planner(planner_path, sampler=SamplerConfig(root_from_feet=root_from_feet)))
    start = plans.standing()
    rng = np.random.default_rng(seed)
    refs = []
    for k, text in enumerate(caption_texts(clips, count, heldout=False)):
        goal = rng.uniform(-WAYPOINT_SQUARE_M / 2, WAYPOINT_SQUARE_M / 2, size=2)
        waypoints = (tuple(float(v) for v in goal),) if k % 2 else ()
        states = plans.states(PlanRequest(text=text, waypoints_xy=waypoints, history=start, seed=seed + k))
        refs.append(reference_from_states(f"plan:{text}", states, robot, model=model))
    return refs


def training_errands(robot: RobotConfig, model: mujoco.MjModel, count: int, seed: int) -> list[ReferenceMotion]:
    """`count` errands drawn as the planner's corpus draws them, from the standing pose (the
    character's, retargeted onto a robot that is not the character)."""
    if robot.retarget is None:
        return [reference_from_states(name, states, robot, model=model) for name, states in _character_errands(robot, model, count, seed)]
    retargeter = Retargeter(robot, model)
    character = retargeter.character
    return [reference_from_states(name, retargeter.onto_robot(states, character.control_hz, np.zeros(2), 0.0, robot.control_hz).states,
                                  robot, model=model)
            for name, states in _character_errands(character, retargeter.character_model, count, seed)]
