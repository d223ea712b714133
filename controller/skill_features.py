"""Network inputs of the skill controller, computed with numpy at run time.

The skill encoder sees the measured state and the next planned state; the decoder sees the
measured state and the latent skill. Both states are expressed in the measured character's
heading frame, so the controller is invariant to where the character stands and which way it
faces, yet sees how far and in which direction the plan's root moves (global root tracking).

For a robot of J hinges and B bodies (its RobotLayout; the humanoid: J = 28, B = 13):

- `qstate` (11 + 2J): root tilt quaternion (yaw removed, 4), root height (1), root linear velocity
  in the heading frame (3), root angular velocity in the root frame (3), hinge angles (J), hinge
  rates (J).
- current features (11 + 2J + 3B): qstate + every body's position in the heading frame (3B).
- target features (9B + 6 + J): the planned frame's body positions (3B), orientations as 6D
  rotations (6B) and root linear and angular velocities (6), all in the measured heading frame,
  and its hinge angles (J).

`FeatureSizes` gives these sizes for a robot layout.
The training code (controller/training/) computes the same numbers in torch; a test checks the
two agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from insactor.sim.layout import FREE_JOINT_QPOS, FREE_JOINT_QVEL, RobotLayout
from insactor.sim.rotations import heading_angle, quat_mul, quat_normalize, quat_to_mat, rotate, yaw_quat

if TYPE_CHECKING:
    from insactor.sim.world import World

QSTATE_ROOT_DIM = 4 + 1 + 3 + 3


@dataclass(frozen=True)
class FeatureSizes:
    """Lengths of the skill features of a robot with `n_hinges` hinges and `n_bodies` state bodies."""

    n_hinges: int
    n_bodies: int

    @classmethod
    def of(cls, layout: RobotLayout) -> FeatureSizes:
        """The feature sizes of a robot layout."""
        return cls(n_hinges=layout.n_joints, n_bodies=layout.n_bodies)

    @property
    def qstate(self) -> int:
        """Length of `qstate`."""
        return QSTATE_ROOT_DIM + 2 * self.n_hinges

    @property
    def current(self) -> int:
        """Length of the current-state features."""
        return self.qstate + 3 * self.n_bodies

    @property
    def target(self) -> int:
        """Length of the target features."""
        return 9 * self.n_bodies + 6 + self.n_hinges

    @property
    def qstate_hinges(self) -> slice:
        """The hinge angles inside `qstate` (and the current features)."""
        return slice(QSTATE_ROOT_DIM, QSTATE_ROOT_DIM + self.n_hinges)

    @property
    def qstate_hinge_rates(self) -> slice:
        """The hinge rates inside `qstate` (and the current features)."""
        return slice(self.qstate_hinges.stop, self.qstate)


def qstate(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Root-invariant joint-space state (..., 11 + 2J) of the robot's qpos (..., nq) and qvel (..., nv)."""
    root_quat = quat_normalize(qpos[..., 3:7])
    yaw = heading_angle(root_quat)
    tilt = quat_normalize(quat_mul(yaw_quat(-yaw), root_quat))
    linvel = rotate(yaw_quat(-yaw), qvel[..., 0:3])
    return np.concatenate(
        [tilt, qpos[..., 2:3], linvel, qvel[..., 3:6], qpos[..., FREE_JOINT_QPOS:], qvel[..., FREE_JOINT_QVEL:]], axis=-1
    )


def current_features(qpos: np.ndarray, qvel: np.ndarray, body_pos_heading: np.ndarray) -> np.ndarray:
    """Current-state features (..., 11 + 2J + 3B): qstate plus body positions (..., B, 3) in the heading frame."""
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
    """Features (..., 9B + 6 + J) of a planned frame seen from the measured character's heading frame.

    Target body quantities are in the target's own heading frame (as in the state layout):
    positions (..., B, 3), quaternions (..., B, 4), root velocities (..., 3).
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
    """Body positions (B, 3) of the world's robot in its heading frame."""
    pos = world.data.xpos[world.index.body_ids]
    yaw = heading_angle(world.data.qpos[3:7])
    origin = np.array([pos[0, 0], pos[0, 1], 0.0])
    return rotate(np.broadcast_to(yaw_quat(-yaw), (len(pos), 4)), pos - origin)
