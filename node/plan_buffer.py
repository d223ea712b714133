"""The plan buffer: the active plan and the next one, stamped with control ticks, and plan checks.

The loop offers every result it polls; a plan becomes active at its install tick (as soon as it
arrives in paced runs, at request tick + budget in headless runs). Swapping is one reference
assignment in the loop's own thread, so reading the active plan never waits."""

from __future__ import annotations

import numpy as np

from insactor.controller.skill_features import PlanTargets
from insactor.node.config import PlanLimits
from insactor.node.messages import PlanResult


def _checks(targets: PlanTargets, limits: PlanLimits) -> dict[str, np.ndarray]:
    p = targets.parts
    per_frame = [p.xy, p.yaw[:, None], p.body_pos.reshape(len(p.xy), -1), p.body_quat.reshape(len(p.xy), -1),
                 p.root_linvel, p.root_angvel, p.hinges]
    finite = np.all(np.isfinite(np.concatenate(per_frame, axis=1)), axis=1)
    with np.errstate(invalid="ignore"):
        height = p.body_pos[:, 0, 2]
        return {
            "non-finite": ~finite,
            "root height": (height < limits.min_root_height_m) | (height > limits.max_root_height_m),
            "body distance": np.linalg.norm(p.body_pos - p.body_pos[:, :1], axis=-1).max(axis=1) > limits.max_body_distance_m,
            "root travel": np.linalg.norm(p.xy - p.xy[:1], axis=1) > limits.max_root_travel_m,
        }


def frame_problems(targets: PlanTargets, limits: PlanLimits) -> dict[str, int]:
    """Per check, how many frames of a plan fail it (only checks that some frame fails): non-finite,
    root height outside its range, a body farther than `max_body_distance_m` from the root, the root
    farther than `max_root_travel_m` from frame 0's."""
    return {name: int(mask.sum()) for name, mask in _checks(targets, limits).items() if mask.any()}


def bad_frames(targets: PlanTargets, limits: PlanLimits) -> int:
    """How many frames of a plan fail any of the checks."""
    return int(np.logical_or.reduce(list(_checks(targets, limits).values())).sum())


class PlanBuffer:
    """The plan being tracked and the one waiting for its install tick."""

    def __init__(self):
        self.active: PlanResult | None = None
        self.pending: PlanResult | None = None
        self.pending_due_tick = 0

    def offer(self, result: PlanResult, due_tick: int) -> None:
        """A checked plan, to become active at `due_tick` (a newer offer replaces an older one)."""
        self.pending = result
        self.pending_due_tick = due_tick

    def install_due(self, tick: int) -> PlanResult | None:
        """Make the pending plan active if it is due at `tick`; the plan installed, if any."""
        if self.pending is None or tick < self.pending_due_tick:
            return None
        self.active, self.pending = self.pending, None
        return self.active

    def frame_for(self, tick: int) -> int | None:
        """The active plan's frame that control tick `tick` steers toward (the next one), None when
        there is no plan or it has run out."""
        if self.active is None:
            return None
        frame = tick - self.active.start_tick + 1
        return frame if 0 <= frame < self.active.targets.frames else None

    def frames_left(self, tick: int) -> int:
        """Frames of the active plan after the one for `tick` (0 without a plan)."""
        frame = self.frame_for(tick)
        return 0 if frame is None else self.active.targets.frames - 1 - frame
