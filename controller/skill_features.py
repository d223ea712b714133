"""Network inputs of the skill controller, computed with numpy at run time.

The skill encoder sees the measured state and the next planned state; the decoder sees the
measured state and the latent skill. Both states are expressed in the measured character's
heading frame, so the controller is invariant to where the character stands and which way it
faces, yet sees how far and in which direction the plan's root moves (global root tracking).

- `qstate` (67): root tilt quaternion (yaw removed, 4), root height (1), root linear velocity in
  the heading frame (3), root angular velocity in the root frame (3), hinge angles (28), hinge
  rates (28).
- current features (106): qstate + every body's position in the heading frame (39).
- target features (151): the planned frame's body positions (39), orientations as 6D rotations
  (78) and root linear and angular velocities (6), all in the measured heading frame, and its
  hinge angles (28).

The training code (controller/training/) computes the same numbers in torch; a test checks the
two agree.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from insactor.sim.rotations import heading_angle, quat_mul, quat_normalize, quat_to_mat, rotate, yaw_quat

if TYPE_CHECKING:
    from insactor.sim.world import World

N_HINGES = 28
N_BODIES = 13
QSTATE_DIM = 4 + 1 + 3 + 3 + 2 * N_HINGES
CURRENT_DIM = QSTATE_DIM + 3 * N_BODIES
TARGET_DIM = 3 * N_BODIES + 6 * N_BODIES + 6 + N_HINGES


def qstate(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Root-invariant joint-space state (..., 67) of robot qpos (..., 35) and qvel (..., 34)."""
    root_quat = quat_normalize(qpos[..., 3:7])
    yaw = heading_angle(root_quat)
    tilt = quat_normalize(quat_mul(yaw_quat(-yaw), root_quat))
    linvel = rotate(yaw_quat(-yaw), qvel[..., 0:3])
    return np.concatenate(
        [tilt, qpos[..., 2:3], linvel, qvel[..., 3:6], qpos[..., 7 : 7 + N_HINGES], qvel[..., 6 : 6 + N_HINGES]], axis=-1
    )


def current_features(qpos: np.ndarray, qvel: np.ndarray, body_pos_heading: np.ndarray) -> np.ndarray:
    """Current-state features (..., 106): qstate plus body positions (..., 13, 3) in the heading frame."""
    lead = body_pos_heading.shape[:-2]
    return np.concatenate([qstate(qpos, qvel), body_pos_heading.reshape(lead + (-1,))], axis=-1)


def rot6d(rot: np.ndarray) -> np.ndarray:
    """6D rotation representation: the first two columns of rotation matrices (..., 3, 3) -> (..., 6)."""
    return np.concatenate([rot[..., :, 0], rot[..., :, 1]], axis=-1)


def target_features(
    current_root_xy: np.ndarray,
    current_yaw: np.ndarray,
    target_root_xy: np.ndarray,
    target_yaw: np.ndarray,
    target_body_pos: np.ndarray,
    target_body_quat: np.ndarray,
    target_root_linvel: np.ndarray,
    target_root_angvel: np.ndarray,
    target_hinges: np.ndarray,
) -> np.ndarray:
    """Features (..., 151) of a planned frame seen from the measured character's heading frame.

    Target body quantities are in the target's own heading frame (as in the state layout):
    positions (..., 13, 3), quaternions (..., 13, 4), root velocities (..., 3).
    """
    dyaw = target_yaw - current_yaw
    turn = yaw_quat(dyaw)
    shift = target_root_xy - current_root_xy
    c, s = np.cos(-current_yaw), np.sin(-current_yaw)
    offset = np.stack([c * shift[..., 0] - s * shift[..., 1], s * shift[..., 0] + c * shift[..., 1], np.zeros_like(c)], -1)
    turn_b = np.broadcast_to(turn[..., None, :], target_body_pos.shape[:-1] + (4,))
    pos = rotate(turn_b, target_body_pos) + offset[..., None, :]
    rot = quat_to_mat(quat_mul(turn_b, target_body_quat))
    lead = pos.shape[:-2]
    return np.concatenate(
        [
            pos.reshape(lead + (-1,)),
            rot6d(rot).reshape(lead + (-1,)),
            rotate(turn, target_root_linvel),
            rotate(turn, target_root_angvel),
            target_hinges,
        ],
        axis=-1,
    )


def body_pos_heading(world: "World") -> np.ndarray:
    """Body positions (13, 3) of the world's robot in its heading frame."""
    pos = world.data.xpos[world.index.body_ids]
    yaw = heading_angle(world.data.qpos[3:7])
    origin = np.array([pos[0, 0], pos[0, 1], 0.0])
    return rotate(np.broadcast_to(yaw_quat(-yaw), (len(pos), 4)), pos - origin)
