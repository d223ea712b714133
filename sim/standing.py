"""The standing pose: every hinge at its `[standing_pose_rad]` angle (0 where the config gives none:
the humanoid's legs straight, arms down), upright, facing +x at the origin, lowered until the
lowest point of the geoms that collide touches the floor."""

from __future__ import annotations

import itertools

import mujoco
import numpy as np

from insactor.robot import RobotConfig
from insactor.sim.model import build_model, model_index
from insactor.sim.state import state_from_data

_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))


def lowest_point_z(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> float:
    """The lowest z (m) of the given geoms' bounding boxes, posed as in `data`."""
    lowest = np.inf
    for g in geoms:
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        corners = data.geom_xpos[g] + (centre + _SIGNS * half) @ data.geom_xmat[g].reshape(3, 3).T
        lowest = min(lowest, float(corners[:, 2].min()))
    return lowest


def standing_qpos(robot: RobotConfig) -> np.ndarray:
    """The robot's joint coordinates (root position, root quaternion, hinges) standing at the origin."""
    model = build_model(robot)
    index = model_index(model, robot)
    data = mujoco.MjData(model)
    qpos = np.zeros(index.layout.nq)
    qpos[3] = 1.0
    qpos[index.layout.hinge_qpos] = robot.standing_positions_rad
    data.qpos[: len(qpos)] = qpos
    mujoco.mj_forward(model, data)
    colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    robot_geoms = np.flatnonzero(np.isin(model.geom_bodyid, index.body_ids) & colliding)
    qpos[2] = -lowest_point_z(model, data, robot_geoms)
    return qpos


def standing_state(robot: RobotConfig, model: mujoco.MjModel | None = None) -> np.ndarray:
    """The standing pose as a character state (sim/state.py layout), still."""
    model = model if model is not None else build_model(robot)
    data = mujoco.MjData(model)
    qpos = standing_qpos(robot)
    data.qpos[: len(qpos)] = qpos
    mujoco.mj_forward(model, data)
    return state_from_data(model, data, model_index(model, robot))
