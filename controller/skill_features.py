"""Network inputs of the skill controller, numpy, one character per call: the control thread's,
the evaluation's and the training data's.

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
  rotations (the first two columns of their rotation matrices, 6B) and root linear and angular
  velocities (6), all in the measured heading frame, and its hinge angles (J).

The root is handled as Python floats and each array part is written by one slice or one matrix
product, so a call costs few numpy calls. `PlanTargets` prepares a reference's frames once (in
the planner worker for a plan): per frame, every 3-vector the target features rotate, in feature
order, so a frame's features are one 3 x 3 product plus the root offset.

`FeatureSizes` gives the sizes for a robot layout. The training code (controller/training/)
computes the same numbers in torch; tests/controller/test_skill_features.py checks the two agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from insactor.controller.reference import TargetParts
from insactor.sim.layout import FREE_JOINT_QPOS, FREE_JOINT_QVEL, RobotLayout
from insactor.sim.rotations import quat_to_mat

if TYPE_CHECKING:
    from insactor.sim.world import World

QSTATE_ROOT_DIM = 4 + 1 + 3 + 3
_XY = np.array([1.0, 1.0, 0.0])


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


def yaw_of(w: float, x: float, y: float, z: float) -> float:
    """Heading (rad) of a quaternion (w, x, y, z): the yaw of its forward axis (sim.rotations.heading_angle)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def heading(qpos: np.ndarray) -> float:
    """The root's heading (rad): the yaw of qpos[3:7] as stored."""
    return yaw_of(*qpos[3:7].tolist())


def heading_transpose(yaw_rad: float, out: np.ndarray) -> np.ndarray:
    """`out` (3, 3) set to the transpose of the rotation about z by `yaw_rad`: row vectors
    times it are the vectors turned by `yaw_rad`."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c, s, -s, c
    return out


def _rotation_buffer() -> np.ndarray:
    """A (3, 3) buffer for `heading_transpose`: z row and column already those of a turn about z."""
    m = np.zeros((3, 3))
    m[2, 2] = 1.0
    return m


def qstate(qpos: np.ndarray, qvel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Root-invariant joint-space state (11 + 2J) of the robot's qpos (nq) and qvel (nv), written
    into `out` (at least 11 + 2J long) when given."""
    n_hinges = len(qpos) - FREE_JOINT_QPOS
    out = np.empty(QSTATE_ROOT_DIM + 2 * n_hinges) if out is None else out
    height, w, x, y, z = qpos[2:7].tolist()
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = (w / norm, x / norm, y / norm, z / norm) if w >= 0 else (-w / norm, -x / norm, -y / norm, -z / norm)
    yaw = yaw_of(w, x, y, z)
    hw, hz = math.cos(-yaw / 2.0), math.sin(-yaw / 2.0)
    tw, tx, ty, tz = hw * w - hz * z, hw * x - hz * y, hw * y + hz * x, hw * z + hz * w
    norm = math.sqrt(tw * tw + tx * tx + ty * ty + tz * tz)
    tilt = (tw / norm, tx / norm, ty / norm, tz / norm) if tw >= 0 else (-tw / norm, -tx / norm, -ty / norm, -tz / norm)
    vx, vy, vz, wx, wy, wz = qvel[0:6].tolist()
    c, s = math.cos(-yaw), math.sin(-yaw)
    out[0:QSTATE_ROOT_DIM] = (*tilt, height, c * vx - s * vy, s * vx + c * vy, vz, wx, wy, wz)
    out[QSTATE_ROOT_DIM : QSTATE_ROOT_DIM + n_hinges] = qpos[FREE_JOINT_QPOS:]
    out[QSTATE_ROOT_DIM + n_hinges : QSTATE_ROOT_DIM + 2 * n_hinges] = qvel[FREE_JOINT_QVEL:]
    return out


def body_pos_heading(qpos: np.ndarray, body_xpos: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """World body positions (B, 3), root body first, seen from the root's heading frame (origin
    under the root), written into `out` (B, 3) when given."""
    rel = body_xpos - body_xpos[0] * _XY
    return np.dot(rel, heading_transpose(-heading(qpos), _rotation_buffer()), out=out)


def current_features(qpos: np.ndarray, qvel: np.ndarray, body_xpos: np.ndarray) -> np.ndarray:
    """Current-state features (11 + 2J + 3B) of the robot's qpos (nq), qvel (nv) and world body
    positions (B, 3)."""
    n = QSTATE_ROOT_DIM + 2 * (len(qpos) - FREE_JOINT_QPOS)
    out = np.empty(n + body_xpos.size)
    qstate(qpos, qvel, out)
    body_pos_heading(qpos, body_xpos, out[n:].reshape(-1, 3))
    return out


def world_features(world: "World") -> np.ndarray:
    """Current-state features of a World's robot (or of anything with its `data` and `index`)."""
    qpos, qvel = world.data.qpos[: world.index.layout.nq], world.data.qvel[: world.index.layout.nv]
    return current_features(qpos, qvel, world.data.xpos[world.index.body_ids])


class PlanTargets:
    """A reference's frames (a plan's or a clip's) ready for the skill target features.

    `rows` (T, 9B + 6 + J) holds each frame's target features as seen from its own root (the hold:
    the frame's pose where the character stands, facing its way); its first 9B + 6 entries are
    3B + 2 vectors (body positions, each body's two rotation columns, root linear and angular
    velocity) that any other viewpoint turns about z, the body positions then shifted by the root
    offset."""

    def __init__(self, parts: TargetParts):
        self.parts = parts
        frames, bodies = parts.body_pos.shape[:2]
        columns = quat_to_mat(parts.body_quat)[..., :2].swapaxes(-1, -2)
        vectors = np.concatenate([parts.body_pos, columns.reshape(frames, 2 * bodies, 3),
                                  parts.root_linvel[:, None], parts.root_angvel[:, None]], axis=1)
        self.rows = np.ascontiguousarray(np.concatenate([vectors.reshape(frames, -1), parts.hinges], axis=1))
        self.n_bodies = bodies
        self.n_vectors = 3 * bodies + 2
        self._xy = parts.xy.tolist()
        self._yaw = parts.yaw.tolist()

    @property
    def frames(self) -> int:
        """Number of frames."""
        return self.parts.frames

    def features(self, frame: int, cur_xy: np.ndarray, cur_yaw: float, in_place: bool = False) -> np.ndarray:
        """Target features (9B + 6 + J) of `frame` seen from the measured character (root at `cur_xy`,
        heading `cur_yaw` rad); `in_place`: the frame's pose where the character stands, facing its way (the hold)."""
        row = self.rows[frame]
        out = row.copy()
        if in_place:
            return out
        b, n = self.n_bodies, 3 * self.n_vectors
        cx, cy = cur_xy.tolist()
        tx, ty = self._xy[frame]
        c, s = math.cos(cur_yaw), math.sin(cur_yaw)
        dx, dy = tx - cx, ty - cy
        vectors = out[:n].reshape(-1, 3)
        np.dot(row[:n].reshape(-1, 3), heading_transpose(self._yaw[frame] - cur_yaw, _rotation_buffer()), out=vectors)
        vectors[:b, :2] += (c * dx + s * dy, -s * dx + c * dy)
        return out
