"""The skill controller following a fixed reference (a clip or a plan) in a MuJoCo world."""

from __future__ import annotations

import numpy as np

from insactor.controller.reference import ReferenceMotion, TargetParts
from insactor.controller.skill_features import PlanTargets, heading, world_features
from insactor.controller.skill_model import SkillModel
from insactor.sim.world import World


class SkillTracker:
    """Gives PD targets each tick: the skill model's answer to (measured state, next reference frame).

    After the reference ends, the last frame stays the target. The model's trained rate limit runs
    from the pose the world is in when the tracker is made."""

    def __init__(self, world: World, model: SkillModel, ref: ReferenceMotion):
        self.world = world
        self.model = model
        self.ref = ref
        self.frames = PlanTargets(TargetParts.of(ref, world.layout))
        self.name = f"{model.name} tracking {ref.name}"
        self.last_targets_rad = world.joint_positions()

    def targets(self, tick: int) -> np.ndarray:
        frame = min(tick + 1, self.ref.frames - 1)
        qpos = self.world.data.qpos
        cur = world_features(self.world)
        tgt = self.frames.features(frame, qpos[:2], heading(qpos))
        self.last_targets_rad = self.model.limit(self.model.act(cur[None], tgt[None])[0], self.last_targets_rad)
        return self.last_targets_rad
