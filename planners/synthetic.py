"""Small kinematically consistent clips made by posing the MuJoCo humanoid, for tests and benchmarks without data.

A "walk" moves the root forward at a constant speed while hips, knees and shoulders swing
sinusoidally; a "turn" does the same along a circle. States are read back from MuJoCo, so they
satisfy the state layout exactly (velocities from the joint rates).
"""

from __future__ import annotations

import mujoco
import numpy as np

from insactor.planners.corpus import PLAN_FPS, ClipStates
from insactor.robot import load_robot
from insactor.sim.model import build_model, model_index
from insactor.sim.rotations import yaw_quat
from insactor.sim.state import state_from_data

PELVIS_HEIGHT_M = 0.85


def posed_clip(name: str, frames: int, speed_m_s: float, turn_rad_s: float, swing_rad: float, loop: bool = True) -> ClipStates:
    """One synthetic clip: root moving at `speed_m_s`, turning at `turn_rad_s`, limbs swinging by `swing_rad`."""
    robot = load_robot()
    model = build_model(robot)
    index = model_index(model, robot)
    data = mujoco.MjData(model)
    joint = {n: k for k, n in enumerate(robot.joint_names)}
    dt = 1.0 / PLAN_FPS
    states = []
    for i in range(frames):
        t = i * dt
        phase = 2 * np.pi * t / (frames * dt)
        yaw = turn_rad_s * t
        if abs(turn_rad_s) > 1e-9:
            radius = speed_m_s / turn_rad_s
            xy = np.array([radius * np.sin(yaw), radius * (1 - np.cos(yaw))])
        else:
            xy = np.array([speed_m_s * t, 0.0])
        q = np.zeros(len(robot.joints))
        dq = np.zeros(len(robot.joints))
        w = 2 * np.pi / (frames * dt)
        for side, sign in (("right", 1.0), ("left", -1.0)):
            q[joint[f"{side}_hip_pitch"]] = sign * swing_rad * np.sin(phase)
            dq[joint[f"{side}_hip_pitch"]] = sign * swing_rad * w * np.cos(phase)
            q[joint[f"{side}_knee"]] = 0.5 * swing_rad * (1 + np.sin(phase + sign * 1.0))
            dq[joint[f"{side}_knee"]] = 0.5 * swing_rad * w * np.cos(phase + sign * 1.0)
            q[joint[f"{side}_shoulder_pitch"]] = -sign * swing_rad * np.sin(phase)
            dq[joint[f"{side}_shoulder_pitch"]] = -sign * swing_rad * w * np.cos(phase)
        data.qpos[:] = model.qpos0
        data.qvel[:] = 0.0
        data.qpos[0:2] = xy
        data.qpos[2] = PELVIS_HEIGHT_M
        data.qpos[3:7] = yaw_quat(yaw)
        data.qpos[index.qpos_adr] = q
        heading = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        data.qvel[0:3] = speed_m_s * heading
        data.qvel[5] = turn_rad_s
        data.qvel[index.qvel_adr] = dq
        mujoco.mj_forward(model, data)
        states.append(state_from_data(model, data, index))
    return ClipStates(name, np.array(states), loop)


def synthetic_clips() -> dict[str, ClipStates]:
    """Three captioned stand-ins (walk, run, left turn) named like the DeepMimic clips."""
    return {
        "humanoid3d_walk": posed_clip("humanoid3d_walk", 36, 1.0, 0.0, 0.4),
        "humanoid3d_run": posed_clip("humanoid3d_run", 24, 3.0, 0.0, 0.8),
        "walker_turn_left0": posed_clip("walker_turn_left0", 36, 1.0, 0.5, 0.4),
    }
