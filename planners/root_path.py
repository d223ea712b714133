"""The plan's root path, heading and x, y, rebuilt from the plan's own root velocities or its standing feet.

A diffused plan's root x, y and its body velocities can disagree: the network's root channel
jumps at patch seams, and inpainting drags the root toward a pinned goal while the legs walk
elsewhere. The skill controller follows both the root path and the body, so the disagreement
becomes skating it cannot do. Here the root x, y after the last known frame is the integral of the
root body's velocity (turned from the heading frame into the world by the plan's own heading);
when the plan has a goal, what the integral leaves between its end and the goal is spread linearly
over those frames, so the plan still ends on the goal and every frame's drift is the same small
step (the remaining distance divided by the frames).

The heading is rebuilt the same way, before the path: the network's root quaternion loses its
length where a plan has turned far from its first frame, and its heading then jumps between
frames far more than the clips' heading does. The root's yaw rate
(its angular velocity about the vertical, a local quantity the network gets right) integrates
to a heading that turns as smoothly as the clips do; the root's tilt is the plan's own (the root
body's orientation in the heading frame). The integral knows nothing of a goal, though, while the
network's heading leans toward it, so the sampler uses the rebuilt heading for plans without a goal
only, and goal plans keep the network's heading (docs/planner.md).

The root's own velocity and the network's legs disagree too: a foot on the floor slides under a
root that follows the velocity. `root_from_feet` rebuilds the path from the feet instead: each
frame's root step keeps the foot that stands where it stands, and follows the velocity where no
foot is down.

These repair a finished plan. `walk_to_goal` works during sampling instead: it shifts the predicted
body velocities so that the root's own velocity path ends on the goal, and the network, given the
shifted x0 at the next step, redraws the legs to match; the linear spread above then has nothing
left to spread.
"""

from __future__ import annotations

import numpy as np

from insactor.planners.kinematics import heading_cos_sin, lowest_corner_steps, velocity_path_xy
from insactor.sim.rotations import heading_angle, quat_mul, quat_normalize, yaw_quat
from insactor.sim.state import StateLayout


def heading_from_yaw_rate(plan: np.ndarray, layout: StateLayout, fps: float, start: int) -> np.ndarray:
    """`plan` (L, dim) with the root orientation from frame `start` on turned by the integral of
    the root's yaw rate from frame `start`'s heading; the tilt is kept (frames up to `start`
    unchanged)."""
    out = np.array(plan, dtype=float, copy=True)
    parts = layout.split(out[start:])
    yaw_rate = parts["body_angvel"][:, 0, 2]
    turned = np.concatenate([[0.0], np.cumsum(0.5 * (yaw_rate[:-1] + yaw_rate[1:])) / fps])
    yaw = heading_angle(quat_normalize(parts["root_quat"][0])) + turned
    root_in_heading = quat_normalize(parts["body_quat"][:, 0])
    tilt = quat_mul(yaw_quat(-heading_angle(root_in_heading)), root_in_heading)
    out[start + 1 :, layout.root_quat] = quat_mul(yaw_quat(yaw), tilt)[1:]
    return out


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


FOOT_SLIP_LIMIT_M_S = 1.0
"""How far (m/s) a frame's root step taken from the feet may depart from the root's own velocity."""


def root_from_feet(plan: np.ndarray, layout: StateLayout, fps: float, start: int, goal_xy: np.ndarray | None,
                   slip_limit_m_s: float = FOOT_SLIP_LIMIT_M_S) -> np.ndarray:
    """`plan` (L, dim) with root x, y from frame `start` on moved so that a foot standing on the floor
    stays where it stands: each frame's root step is the one that keeps the lowest corner of every
    foot in contact (below CONTACT_HEIGHT_M in both frames) in place, averaged over such feet, and the
    root's own velocity step where no foot is down; a step departs from the velocity step by at most
    `slip_limit_m_s` (a foot that touches down or lifts off in one frame would otherwise kick the
    root). With a goal, what is left between the path's end and the goal goes first into the frame
    pairs in which no foot is down, where moving the root slides no foot, at most the slip limit in
    each, and the rest is spread evenly over all pairs, as in `root_from_velocity`."""
    out = np.array(plan, dtype=float, copy=True)
    seq = out[start:]
    if len(seq) < 2:
        return out
    velocity_steps = np.diff(velocity_path_xy(seq, layout, fps), axis=0)
    now, nxt, down = lowest_corner_steps(seq, layout)
    relative_steps = (nxt - now)[..., :2] - np.diff(seq[:, :2], axis=0)[:, None, :]
    feet = down.sum(axis=1)
    stance_steps = -(relative_steps * down[..., None]).sum(axis=1) / np.maximum(feet, 1)[:, None]
    steps = np.where(feet[:, None] > 0, stance_steps, velocity_steps)
    slip = steps - velocity_steps
    slip_m = np.linalg.norm(slip, axis=-1, keepdims=True)
    limit_m = slip_limit_m_s / fps
    steps = velocity_steps + slip * np.minimum(1.0, limit_m / np.maximum(slip_m, 1e-12))
    path = seq[0, :2] + np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)])
    if goal_xy is not None:
        path = path + _spread_off_the_feet(np.asarray(goal_xy, dtype=float) - path[-1], feet == 0, limit_m)
    out[start:, layout.root_pos.start : layout.root_pos.start + 2] = path
    return out


def _spread_off_the_feet(left_xy: np.ndarray, unsupported: np.ndarray, step_m: float) -> np.ndarray:
    """Offsets (pairs + 1, 2) that add up to `left_xy` along a path: first in the frame pairs where no
    foot is down (where moving the root slides no foot), at most `step_m` in each, and what those
    cannot take spread evenly over every pair."""
    distance_m = float(np.linalg.norm(left_xy))
    if distance_m == 0.0:
        return np.zeros((len(unsupported) + 1, 2))
    off_feet_m = min(distance_m / max(int(unsupported.sum()), 1), step_m) * unsupported
    per_pair_m = off_feet_m + (distance_m - off_feet_m.sum()) / len(unsupported)
    return np.concatenate([[0.0], np.cumsum(per_pair_m) / distance_m])[:, None] * left_xy


def walk_to_goal(plan: np.ndarray, layout: StateLayout, fps: float, start: int, goal_xy: np.ndarray) -> np.ndarray:
    """`plan` (L, dim) with one constant world-frame velocity added to every body's linear velocity
    from frame `start + 1` on (turned into each frame's heading frame by the plan's own heading), the
    one that makes the root's own velocity path from frame `start` end on `goal_xy`. Applied to the
    predicted x0 at every DDIM step, the network redraws the legs for the faster (or turned) body,
    so the body walks to the goal instead of the root being dragged there at the end."""
    out = np.array(plan, dtype=float, copy=True)
    moving = len(out) - 2 - start
    if moving < 1:
        return out
    end = velocity_path_xy(out[start:], layout, fps)[-1]
    dv = (np.asarray(goal_xy, dtype=float) - end) * fps / moving
    c, s = heading_cos_sin(out[start + 1 :, layout.root_quat])
    velocity = out[start + 1 :, layout.body_linvel].reshape(len(c), layout.n_bodies, 3)
    velocity[:, :, :2] += np.stack([c * dv[0] + s * dv[1], -s * dv[0] + c * dv[1]], axis=-1)[:, None, :]
    out[start + 1 :, layout.body_linvel] = velocity.reshape(len(c), -1)
    return out
