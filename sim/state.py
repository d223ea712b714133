"""The one per-frame character state that the planner, the skill controller and evaluation share.

A state is a flat float vector of `StateLayout.dim` numbers, in this order:

| slice         | size   | meaning                                                                 |
|---------------|--------|-------------------------------------------------------------------------|
| `root_pos`    | 3      | root (pelvis) position in the world, m                                  |
| `root_quat`   | 4      | root orientation in the world, quaternion w, x, y, z                    |
| `body_pos`    | 3 x B  | every body's origin in the heading frame, m                             |
| `body_quat`   | 4 x B  | every body's orientation in the heading frame, quaternion w, x, y, z    |
| `body_linvel` | 3 x B  | every body origin's linear velocity in the heading frame, m/s           |
| `body_angvel` | 3 x B  | every body's angular velocity in the heading frame, rad/s               |

B is the number of bodies (13 for the humanoid, root first, in model order). The heading frame
sits on the floor under the root: its origin is (root x, root y, 0) and it is turned by the root's
yaw (heading) about the world z axis, so heights stay heights. The body blocks are each stored
body-major (body 0's three numbers, then body 1's, ...).

`state_from_data` reads a state from MuJoCo data; `state_to_qpos_qvel` turns one back into joint
coordinates, so the simulation can be reset to any state, such as a plan frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from insactor.sim.rotations import (
    axis_angle_to_quat,
    heading_angle,
    hinge_angles,
    quat_mul,
    quat_normalize,
    quat_to_mat,
    rotate,
    yaw_quat,
)

if TYPE_CHECKING:
    from insactor.sim.model import ModelIndex


@dataclass(frozen=True)
class StateLayout:
    """Slices of the flat state vector for a character with `body_names` (root first)."""

    body_names: tuple[str, ...]

    @property
    def n_bodies(self) -> int:
        return len(self.body_names)

    @property
    def dim(self) -> int:
        return self.body_angvel.stop

    @property
    def root_pos(self) -> slice:
        return slice(0, 3)

    @property
    def root_quat(self) -> slice:
        return slice(3, 7)

    @property
    def body_pos(self) -> slice:
        return slice(7, 7 + 3 * self.n_bodies)

    @property
    def body_quat(self) -> slice:
        start = self.body_pos.stop
        return slice(start, start + 4 * self.n_bodies)

    @property
    def body_linvel(self) -> slice:
        start = self.body_quat.stop
        return slice(start, start + 3 * self.n_bodies)

    @property
    def body_angvel(self) -> slice:
        start = self.body_linvel.stop
        return slice(start, start + 3 * self.n_bodies)

    def split(self, states: np.ndarray) -> dict[str, np.ndarray]:
        """Named views of a (..., dim) state array; body blocks reshaped to (..., B, 3 or 4)."""
        lead = states.shape[:-1]
        b = self.n_bodies
        return {
            "root_pos": states[..., self.root_pos],
            "root_quat": states[..., self.root_quat],
            "body_pos": states[..., self.body_pos].reshape(lead + (b, 3)),
            "body_quat": states[..., self.body_quat].reshape(lead + (b, 4)),
            "body_linvel": states[..., self.body_linvel].reshape(lead + (b, 3)),
            "body_angvel": states[..., self.body_angvel].reshape(lead + (b, 3)),
        }

    def join(
        self,
        root_pos: np.ndarray,
        root_quat: np.ndarray,
        body_pos: np.ndarray,
        body_quat: np.ndarray,
        body_linvel: np.ndarray,
        body_angvel: np.ndarray,
    ) -> np.ndarray:
        """The flat (..., dim) state array of its named parts (the inverse of `split`)."""
        lead = root_pos.shape[:-1]
        parts = [root_pos, root_quat, body_pos, body_quat, body_linvel, body_angvel]
        return np.concatenate([p.reshape(lead + (-1,)) for p in parts], axis=-1)


def world_to_heading(
    root_pos: np.ndarray, root_quat: np.ndarray, pos: np.ndarray, quat: np.ndarray, linvel: np.ndarray, angvel: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Express world-frame body quantities (..., B, k) in the heading frame of the root."""
    inv_heading = yaw_quat(-heading_angle(root_quat))[..., None, :]
    origin = root_pos * np.array([1.0, 1.0, 0.0])
    inv_b = np.broadcast_to(inv_heading, pos.shape[:-1] + (4,))
    return (
        rotate(inv_b, pos - origin[..., None, :]),
        quat_normalize(quat_mul(inv_b, quat)),
        rotate(inv_b, linvel),
        rotate(inv_b, angvel),
    )


def heading_to_world(
    root_pos: np.ndarray, root_quat: np.ndarray, pos: np.ndarray, quat: np.ndarray, linvel: np.ndarray, angvel: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Express heading-frame body quantities (..., B, k) in the world (the inverse of world_to_heading)."""
    heading = yaw_quat(heading_angle(root_quat))[..., None, :]
    origin = root_pos * np.array([1.0, 1.0, 0.0])
    h = np.broadcast_to(heading, pos.shape[:-1] + (4,))
    return (
        rotate(h, pos) + origin[..., None, :],
        quat_normalize(quat_mul(h, quat)),
        rotate(h, linvel),
        rotate(h, angvel),
    )


def world_body_kinematics(model: mujoco.MjModel, data: mujoco.MjData, index: ModelIndex) -> tuple[np.ndarray, ...]:
    """World position, orientation, linear and angular velocity of every robot body (B, k each).

    Needs kinematics and velocities computed for the current qpos/qvel: after mj_forward (World.step
    runs it), not straight after mj_step, whose body poses are one substep old.
    """
    ids = index.body_ids
    pos = data.xpos[ids].copy()
    quat = data.xquat[ids].copy()
    linvel = np.empty((len(ids), 3))
    angvel = np.empty((len(ids), 3))
    vel = np.empty(6)
    for k, b in enumerate(ids):
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, int(b), vel, 0)
        angvel[k] = vel[:3]
        linvel[k] = vel[3:]
    return pos, quat, linvel, angvel


def state_from_data(model: mujoco.MjModel, data: mujoco.MjData, index: ModelIndex) -> np.ndarray:
    """The flat state of the character as MuJoCo data has it now."""
    pos, quat, linvel, angvel = world_body_kinematics(model, data, index)
    root_pos, root_quat = pos[0], quat_normalize(quat[0])
    local = world_to_heading(root_pos, root_quat, pos, quat, linvel, angvel)
    return index.layout.state.join(root_pos, root_quat, *local)


def state_to_qpos_qvel(model: mujoco.MjModel, index: ModelIndex, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint coordinates (qpos, qvel of the whole model) that reproduce `state` exactly when it is
    kinematically consistent (e.g. read from the sim); otherwise the nearest joint configuration.

    Joint angles come from the parent-to-child rotations, joint velocities from the relative
    angular velocities; body positions follow from the kinematic tree and are not used.
    """
    parts = index.layout.state.split(np.asarray(state, dtype=float))
    root_pos, root_quat = parts["root_pos"], quat_normalize(parts["root_quat"])
    _, quat, linvel, angvel = heading_to_world(
        root_pos, root_quat, parts["body_pos"], parts["body_quat"], parts["body_linvel"], parts["body_angvel"]
    )
    rot = quat_to_mat(quat)
    qpos = model.qpos0.copy()
    qvel = np.zeros(model.nv)
    root_jnt = int(model.body_jntadr[index.root_body])
    qa, va = int(model.jnt_qposadr[root_jnt]), int(model.jnt_dofadr[root_jnt])
    qpos[qa : qa + 3] = root_pos
    qpos[qa + 3 : qa + 7] = root_quat
    qvel[va : va + 3] = linvel[0]
    qvel[va + 3 : va + 6] = rot[0].T @ angvel[0]
    slot = {int(b): k for k, b in enumerate(index.body_ids)}
    for k, b in enumerate(index.body_ids[1:], start=1):
        njnt = int(model.body_jntnum[b])
        if njnt == 0:
            continue
        first = int(model.body_jntadr[b])
        axes = model.jnt_axis[first : first + njnt]
        p = slot[int(model.body_parentid[b])]
        rel = rot[p].T @ rot[k]
        angles = hinge_angles(rel, axes)
        omega_rel = rot[k].T @ (angvel[k] - angvel[p])
        qpos[model.jnt_qposadr[first] : model.jnt_qposadr[first] + njnt] = angles
        qvel[model.jnt_dofadr[first] : model.jnt_dofadr[first] + njnt] = _hinge_rates(angles, axes, omega_rel)
    return qpos, qvel


def _hinge_rates(angles: np.ndarray, axes: np.ndarray, omega_child: np.ndarray) -> np.ndarray:
    """Hinge rates of an intrinsic chain whose child-frame angular velocity is `omega_child`."""
    if len(axes) == 1:
        return np.array([omega_child @ axes[0]])
    columns = []
    for k in range(len(axes)):
        tail = np.eye(3)
        for m in range(k + 1, len(axes)):
            tail = tail @ quat_to_mat(axis_angle_to_quat(axes[m], angles[m]))
        columns.append(tail.T @ axes[k])
    jac = np.stack(columns, axis=1)
    return np.linalg.lstsq(jac, omega_child, rcond=None)[0]


def set_state(model: mujoco.MjModel, data: mujoco.MjData, index: ModelIndex, state: np.ndarray) -> None:
    """Reset MuJoCo data to a character state (positions and velocities), then recompute kinematics."""
    qpos, qvel = state_to_qpos_qvel(model, index, state)
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    mujoco.mj_forward(model, data)

