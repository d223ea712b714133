"""The plan's root path rebuilt from the plan's own root velocity.

A diffused plan's root x, y and its body velocities can disagree: the network's root channel
jumps at patch seams, and inpainting drags the root toward a pinned goal while the legs walk
elsewhere. The skill controller follows both the root path and the body, so the disagreement
becomes skating it cannot do. Here the root x, y after the last known frame is the integral of the
root body's velocity (turned from the heading frame into the world by the plan's own heading);
when the plan has a goal, what the integral leaves between its end and the goal is spread linearly
over those frames, so the plan still ends on the goal and every frame's drift is the same small
step (the remaining distance divided by the frames).
"""

from __future__ import annotations

import numpy as np

from insactor.planners.kinematics import velocity_path_xy
from insactor.sim.state import StateLayout


def root_from_velocity(plan: np.ndarray, layout: StateLayout, fps: float, start: int, goal_xy: np.ndarray | None) -> np.ndarray:
    """`plan` (L, dim) with root x, y from frame `start` on taken from its velocity (frame `start`'s
    own root x, y kept), ending on `goal_xy` when one is given."""
    out = np.array(plan, dtype=float, copy=True)
    path = velocity_path_xy(out[start:], layout, fps)
    if goal_xy is not None and len(path) > 1:
        ramp = np.linspace(0.0, 1.0, len(path))[:, None]
        path = path + ramp * (np.asarray(goal_xy, dtype=float) - path[-1])
    out[start:, layout.root_pos.start : layout.root_pos.start + 2] = path
    return out
