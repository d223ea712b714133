"""Worker-side conversions: executed joint coordinates -> planner history states, plan states ->
the per-frame parts the skill loop tracks (hinge angles vectorised over frames)."""

from __future__ import annotations

import mujoco
import numpy as np

from insactor.controller.reference import TargetParts
from insactor.node.messages import PlannedPosture
from insactor.robot import FallConfig
from insactor.sim.model import ModelIndex
from insactor.sim.rotations import hinge_angles, quat_normalize, quat_to_mat
from insactor.sim.state import heading_to_world, world_to_heading


def states_from_joints(model: mujoco.MjModel, index: ModelIndex, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Character states (H, dim) of robot joint coordinates (H, nq) and (H, nv): `state_from_data`
    of each frame, bit for bit (tests/node/test_plan_parts.py), with only the stages of the forward
    pass that body poses and velocities need (kinematics, com positions, com velocities) per frame
    and the change to the heading frame done for all frames at once."""
    data = mujoco.MjData(model)
    ids = index.body_ids
    n, b = len(qpos), len(ids)
    pos, quat = np.empty((n, b, 3)), np.empty((n, b, 4))
    linvel, angvel = np.empty((n, b, 3)), np.empty((n, b, 3))
    vel = np.empty(6)
    for k, (q, v) in enumerate(zip(qpos, qvel)):
        data.qpos[: len(q)] = q
        data.qvel[: len(v)] = v
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        pos[k], quat[k] = data.xpos[ids], data.xquat[ids]
        for j, body in enumerate(ids):
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, int(body), vel, 0)
            angvel[k, j], linvel[k, j] = vel[:3], vel[3:]
    root_pos, root_quat = pos[:, 0], quat_normalize(quat[:, 0])
    local = world_to_heading(root_pos, root_quat, pos, quat, linvel, angvel)
    return index.layout.state.join(root_pos, root_quat, *local)


def plan_hinges(model: mujoco.MjModel, index: ModelIndex, states: np.ndarray) -> np.ndarray:
    """Hinge angles (N, joints) in config order of each state: the nearest joint configuration,
    as `sim.state.state_to_qpos_qvel` gives it, computed for all frames at once."""
    layout = index.layout.state
    parts = layout.split(np.asarray(states, dtype=float))
    _, quat, _, _ = heading_to_world(parts["root_pos"], parts["root_quat"], parts["body_pos"], parts["body_quat"],
                                     parts["body_linvel"], parts["body_angvel"])
    rot = quat_to_mat(quat)
    slot = {int(b): k for k, b in enumerate(index.body_ids)}
    qpos = np.zeros((len(states), model.nq))
    for k, b in enumerate(index.body_ids[1:], start=1):
        njnt = int(model.body_jntnum[b])
        if njnt == 0:
            continue
        first = int(model.body_jntadr[b])
        p = slot[int(model.body_parentid[b])]
        rel = np.einsum("nji,njk->nik", rot[:, p], rot[:, k])
        adr = int(model.jnt_qposadr[first])
        qpos[:, adr : adr + njnt] = hinge_angles(rel, model.jnt_axis[first : first + njnt])
    return qpos[:, index.qpos_adr]


def plan_parts(model: mujoco.MjModel, index: ModelIndex, states: np.ndarray) -> TargetParts:
    """The pieces of a plan's frames that the skill target features are made of."""
    return TargetParts.from_states(states, plan_hinges(model, index, states), index.layout.state)


def planned_posture(index: ModelIndex, states: np.ndarray, fall: FallConfig) -> PlannedPosture:
    """Which of a plan's frames break the robot's fall test by design (a crawl's low pelvis, a
    cartwheel's inverted torso): pelvis height and torso tilt of each frame against `fall`."""
    parts = index.layout.state.split(np.asarray(states, dtype=float))
    torso = int(np.flatnonzero(index.body_ids == index.torso_body)[0])
    up_z = quat_to_mat(quat_normalize(parts["body_quat"][:, torso]))[:, 2, 2]
    tilt = np.arccos(np.clip(up_z, -1.0, 1.0))
    return PlannedPosture(low=parts["root_pos"][:, 2] < fall.min_pelvis_height_m, tilted=tilt > fall.max_torso_tilt_rad)
