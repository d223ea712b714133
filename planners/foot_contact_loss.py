"""Foot-contact loss of the planner's training (torch): where a foot stands in the reference, the
predicted plan's foot must move over the floor as the reference's does, under the root path the
sampler rebuilds from the plan's velocity.

The sampler takes the root's x, y step from frame t to t+1 as the root body's velocity at t
(heading frame) over one frame (`kinematics.velocity_path_xy`), so a foot's world step is, in
frame t's heading frame, `v_root(t) / fps + Rz(dpsi) p_foot(t+1) - p_foot(t)`, dpsi being the
heading change, taken for the foot's lowest corner (the point it stands or pivots on, as the
skating measure takes it). Where the reference has that foot down in both frames (its lowest
corner below `kinematics.CONTACT_HEIGHT_M`), the loss is the mean squared difference of that step
(as a speed, m/s) between the prediction and the reference. It is zero on the reference itself, so
it asks for legs and root velocity that agree as the data's do and nothing more (a loss on the
predicted foot speed itself would have its minimum at a plan that stands still).
"""

from __future__ import annotations

import numpy as np
import torch

from insactor.planners.kinematics import FOOT_BODIES, foot_box_corners_m, foot_corners, lowest_corner_steps
from insactor.sim.state import StateLayout


def reference_contacts(windows: np.ndarray, layout: StateLayout) -> tuple[np.ndarray, np.ndarray]:
    """For each frame pair of each (L, dim) window and each foot of FOOT_BODIES: whether the foot is
    down in both frames by the skating measure's test (N, L-1, 2) bool, and which of its box's
    corners is the lowest in the first frame (N, L-1, 2) int, the corner order of `kinematics.foot_box_corners_m`."""
    down, lowest = [], []
    for w in windows:
        corners = foot_corners(w, layout)
        lowest.append(np.argmin(corners[:-1, ..., 2], axis=-1))
        down.append(lowest_corner_steps(w, layout)[2])
    return np.stack(down), np.stack(lowest)


def rotate_by_quat(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """`v` (..., 3) rotated by the quaternions `q` (..., 4, w first), taken at unit length."""
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * torch.linalg.cross(u, v, dim=-1)
    return v + w * t + torch.linalg.cross(u, t, dim=-1)


class FootContactLoss:
    """Mean squared difference (m/s)^2 between predicted and reference world velocities of the feet
    over the reference's contact frame pairs, on plans in normalised units (`mean`, `std` of the features)."""

    def __init__(self, layout: StateLayout, fps: float, mean: np.ndarray, std: np.ndarray):
        self.fps = fps
        self.mean = torch.tensor(mean, dtype=torch.float32)
        self.std = torch.tensor(std, dtype=torch.float32)
        feet = [layout.body_names.index(n) for n in FOOT_BODIES]
        self.foot_pos = torch.tensor(np.arange(layout.dim)[layout.body_pos].reshape(layout.n_bodies, 3)[feet])
        self.foot_quat = torch.tensor(np.arange(layout.dim)[layout.body_quat].reshape(layout.n_bodies, 4)[feet])
        self.corners_m = torch.tensor(foot_box_corners_m(), dtype=torch.float32)
        self.root_velocity_xy = torch.tensor(np.arange(layout.dim)[layout.body_linvel][:2])
        self.root_quat = torch.tensor(np.arange(layout.dim)[layout.root_quat])

    def foot_steps_m_s(self, normalised: torch.Tensor, lowest: torch.Tensor) -> torch.Tensor:
        """(B, L-1, 2 feet, 2) horizontal world velocity between frames of each foot's corner
        `lowest` (B, L-1, 2), in frame t's heading frame."""
        x = normalised * self.std.to(normalised) + self.mean.to(normalised)
        w, qx, qy, qz = x[..., self.root_quat].unbind(-1)
        forward = torch.stack([w * w + qx * qx - qy * qy - qz * qz, 2 * (w * qz + qx * qy)], -1)
        forward = forward / forward.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        cos = (forward[:, 1:] * forward[:, :-1]).sum(-1)
        sin = forward[:, :-1, 0] * forward[:, 1:, 1] - forward[:, :-1, 1] * forward[:, 1:, 0]
        offset = self.corners_m.to(x)[lowest]
        feet_pos, feet_quat = x[..., self.foot_pos], x[..., self.foot_quat]
        now = (feet_pos[:, :-1] + rotate_by_quat(feet_quat[:, :-1], offset))[..., :2]
        nxt = (feet_pos[:, 1:] + rotate_by_quat(feet_quat[:, 1:], offset))[..., :2]
        c, s = cos[..., None], sin[..., None]
        turned = torch.stack([c * nxt[..., 0] - s * nxt[..., 1], s * nxt[..., 0] + c * nxt[..., 1]], -1)
        root_step = x[:, :-1][..., self.root_velocity_xy][:, :, None, :] / self.fps
        return (root_step + turned - now) * self.fps

    def __call__(self, predicted: torch.Tensor, reference: torch.Tensor, contacts: torch.Tensor, lowest: torch.Tensor) -> torch.Tensor:
        """The loss of predicted plans (B, L, dim) against the reference plans, their contacts and
        lowest corners (B, L-1, 2 each, `reference_contacts`)."""
        with torch.no_grad():
            want = self.foot_steps_m_s(reference, lowest)
        speed_sq = ((self.foot_steps_m_s(predicted, lowest) - want) ** 2).sum(-1)
        mask = contacts.to(speed_sq)
        return (speed_sq * mask).sum() / mask.sum().clamp_min(1.0)
