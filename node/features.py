"""The skill model's input features on the control thread, fast: the same numbers as
`controller.skill_features` (tests/node/test_features.py checks them to 1e-12), with the per-frame
rotation matrices of a plan computed once, in the worker, and small rotations as 2 x 2 math.

For one character per call the generic batched helpers spend most of their time in numpy call
overhead; these keep the skill tick short enough for a 480 Hz inner loop on a loaded core."""

from __future__ import annotations

import math

import numpy as np

from insactor.controller.reference import TargetParts
from insactor.sim.layout import FREE_JOINT_QPOS, FREE_JOINT_QVEL
from insactor.sim.rotations import quat_to_mat


def rz(yaw: float) -> np.ndarray:
    """Rotation matrix about z by `yaw` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def heading(qpos: np.ndarray) -> float:
    """The root's yaw (rad), as sim.rotations.heading_angle."""
    w, x, y, z = qpos[3:7]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def current_features(qpos: np.ndarray, qvel: np.ndarray, body_xpos: np.ndarray) -> np.ndarray:
    """Current-state features (FeatureSizes.current) of the robot's qpos (nq), qvel (nv) and world
    body positions (B, 3)."""
    q = qpos[3:7] / math.sqrt(float(qpos[3:7] @ qpos[3:7]))
    if q[0] < 0:
        q = -q
    w, x, y, z = q
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    hw, hz = math.cos(-yaw / 2.0), math.sin(-yaw / 2.0)
    tilt = np.array([hw * w - hz * z, hw * x - hz * y, hw * y + hz * x, hw * z + hz * w])
    tilt /= math.sqrt(float(tilt @ tilt))
    if tilt[0] < 0:
        tilt = -tilt
    inv = rz(-yaw)
    raw_yaw = heading(qpos)
    inv_body = rz(-raw_yaw)
    rel = body_xpos - np.array([body_xpos[0, 0], body_xpos[0, 1], 0.0])
    return np.concatenate([tilt, qpos[2:3], inv @ qvel[0:3], qvel[3:6], qpos[FREE_JOINT_QPOS:], qvel[FREE_JOINT_QVEL:], (rel @ inv_body.T).ravel()])


class PlanTargets:
    """A plan's frames ready for the skill target features: the parts plus each body's rotation
    matrix columns (T, B, 3, 2), computed once per plan."""

    def __init__(self, parts: TargetParts):
        self.parts = parts
        self.rot2 = quat_to_mat(parts.body_quat)[..., :2]

    @property
    def frames(self) -> int:
        """Number of frames."""
        return self.parts.frames

    def features(self, frame: int, cur_xy: np.ndarray, cur_yaw: float, in_place: bool = False) -> np.ndarray:
        """Target features (FeatureSizes.target) of `frame` seen from the measured character (root at `cur_xy`, heading
        `cur_yaw`); `in_place`: the frame's pose where the character stands, facing its way (the hold)."""
        p = self.parts
        txy, tyaw = (cur_xy, cur_yaw) if in_place else (p.xy[frame], float(p.yaw[frame]))
        turn = rz(tyaw - cur_yaw)
        c, s = math.cos(cur_yaw), math.sin(cur_yaw)
        dx, dy = float(txy[0] - cur_xy[0]), float(txy[1] - cur_xy[1])
        pos = p.body_pos[frame] @ turn.T + np.array([c * dx + s * dy, -s * dx + c * dy, 0.0])
        rot = np.einsum("ij,bjk->bik", turn, self.rot2[frame])
        rot6 = np.concatenate([rot[:, :, 0], rot[:, :, 1]], axis=-1)
        return np.concatenate([pos.ravel(), rot6.ravel(), turn @ p.root_linvel[frame], turn @ p.root_angvel[frame], p.hinges[frame]])
