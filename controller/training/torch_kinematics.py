"""Differentiable kinematics and skill features in torch, the twin of controller/skill_features.py.

Forward kinematics of the humanoid from (root height, root tilt, hinge angles) gives body positions
in the heading frame; the target features are the same numbers the run time computes with numpy.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch

from insactor.controller.skill_features import FeatureSizes
from insactor.sim.layout import FREE_JOINT_QPOS, FREE_JOINT_QVEL
from insactor.sim import rotations
from insactor.sim.model import ModelIndex


def quat_to_mat(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4), w x y z (normalised here): sim.rotations.quat_to_mat in torch."""
    return rotations.quat_to_mat(q / q.norm(dim=-1, keepdim=True), torch.stack)


def yaw_mat(yaw: torch.Tensor) -> torch.Tensor:
    """Rotation matrices about world z."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    zero, one = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack([torch.stack([c, -s, zero], -1), torch.stack([s, c, zero], -1), torch.stack([zero, zero, one], -1)], -2)


class HumanoidFK(torch.nn.Module):
    """Body positions and orientations of the robot from its root pose and hinge angles."""

    def __init__(self, model: mujoco.MjModel, index: ModelIndex):
        super().__init__()
        self.sizes = FeatureSizes.of(index.layout)
        ids = [int(b) for b in index.body_ids]
        slot = {b: k for k, b in enumerate(ids)}
        self.parents = [-1] + [slot[int(model.body_parentid[b])] for b in ids[1:]]
        self.register_buffer("offsets", torch.tensor(model.body_pos[ids], dtype=torch.float32))
        self.hinges: list[list[int]] = []
        axes = []
        for b in ids:
            first, n = int(model.body_jntadr[b]), int(model.body_jntnum[b])
            hinge_cols = [int(model.jnt_qposadr[j]) - FREE_JOINT_QPOS for j in range(first, first + n)
                          if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
            self.hinges.append(hinge_cols)
        axes = np.zeros((self.sizes.n_hinges, 3))
        for j in range(model.njnt):
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                axes[int(model.jnt_qposadr[j]) - FREE_JOINT_QPOS] = model.jnt_axis[j]
        a = torch.tensor(axes, dtype=torch.float32)
        skew = torch.zeros(self.sizes.n_hinges, 3, 3)
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = a[:, 2], -a[:, 1], a[:, 0]
        self.register_buffer("skew", skew)
        self.register_buffer("outer", a[:, :, None] * a[:, None, :])

    def hinge_rotations(self, hinges: torch.Tensor) -> torch.Tensor:
        """Rotation matrices (..., J, 3, 3) of every hinge, all at once (Rodrigues)."""
        c, s = torch.cos(hinges)[..., None, None], torch.sin(hinges)[..., None, None]
        return c * torch.eye(3) + s * self.skew + (1 - c) * self.outer

    def forward(self, root_pos: torch.Tensor, root_rot: torch.Tensor, hinges: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Positions (..., B, 3) and rotations (..., B, 3, 3) of every body, in the frame of root_pos/root_rot."""
        rh = self.hinge_rotations(hinges)
        pos, rot = [root_pos], [root_rot]
        for k in range(1, len(self.parents)):
            p = self.parents[k]
            r = rot[p]
            for col in self.hinges[k]:
                r = r @ rh[..., col, :, :]
            pos.append(pos[p] + (rot[p] @ self.offsets[k].unsqueeze(-1)).squeeze(-1))
            rot.append(r)
        return torch.stack(pos, -2), torch.stack(rot, -3)


def rot6d(rot: torch.Tensor) -> torch.Tensor:
    """First two columns of rotation matrices (..., 3, 3) -> (..., 6)."""
    return torch.cat([rot[..., :, 0], rot[..., :, 1]], -1)


def qstate(qpos: torch.Tensor, qvel: torch.Tensor) -> torch.Tensor:
    """Torch twin of skill_features.qstate for rows of qpos (..., nq) and qvel (..., nv) at once."""
    root = qpos[..., 3:7] / qpos[..., 3:7].norm(dim=-1, keepdim=True)
    w, x, y, z = torch.where(root[..., :1] < 0, -root, root).unbind(-1)
    yaw = torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    hw, hz = torch.cos(-yaw / 2), torch.sin(-yaw / 2)
    tilt = torch.stack([hw * w - hz * z, hw * x - hz * y, hw * y + hz * x, hw * z + hz * w], -1)
    tilt = tilt / tilt.norm(dim=-1, keepdim=True)
    c, s = torch.cos(-yaw), torch.sin(-yaw)
    linvel = torch.stack([c * qvel[..., 0] - s * qvel[..., 1], s * qvel[..., 0] + c * qvel[..., 1], qvel[..., 2]], -1)
    return torch.cat([torch.where(tilt[..., :1] < 0, -tilt, tilt), qpos[..., 2:3], linvel, qvel[..., 3:FREE_JOINT_QVEL],
                      qpos[..., FREE_JOINT_QPOS:], qvel[..., FREE_JOINT_QVEL:]], -1)


def heading_frame_bodies(fk: HumanoidFK, qstate: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Body positions and rotations in the heading frame from a qstate (..., 11 + 2J)."""
    tilt = qstate[..., 0:4]
    height = qstate[..., 4:5]
    root_pos = torch.cat([torch.zeros_like(height), torch.zeros_like(height), height], -1)
    hinges = qstate[..., fk.sizes.qstate_hinges]
    return fk(root_pos, quat_to_mat(tilt), hinges)


def target_features(
    current_xy: torch.Tensor,
    current_yaw: torch.Tensor,
    target_xy: torch.Tensor,
    target_yaw: torch.Tensor,
    target_body_pos: torch.Tensor,
    target_body_rot: torch.Tensor,
    target_root_linvel: torch.Tensor,
    target_root_angvel: torch.Tensor,
    target_hinges: torch.Tensor,
) -> torch.Tensor:
    """Torch twin of skill_features.PlanTargets.features, batched (target rotations as matrices (..., B, 3, 3))."""
    turn = yaw_mat(target_yaw - current_yaw)
    shift = target_xy - current_xy
    c, s = torch.cos(-current_yaw), torch.sin(-current_yaw)
    offset = torch.stack([c * shift[..., 0] - s * shift[..., 1], s * shift[..., 0] + c * shift[..., 1], torch.zeros_like(c)], -1)
    pos = (turn.unsqueeze(-3) @ target_body_pos.unsqueeze(-1)).squeeze(-1) + offset.unsqueeze(-2)
    rot = turn.unsqueeze(-3) @ target_body_rot
    lead = pos.shape[:-2]
    return torch.cat(
        [
            pos.reshape(lead + (-1,)),
            rot6d(rot).reshape(lead + (-1,)),
            (turn @ target_root_linvel.unsqueeze(-1)).squeeze(-1),
            (turn @ target_root_angvel.unsqueeze(-1)).squeeze(-1),
            target_hinges,
        ],
        -1,
    )
