"""Reference motions for the skill controller: clips (looping ones extended), as arrays per frame.

A `ReferenceMotion` holds, for every frame, the joint coordinates to reset the sim to, the state
in the sim/state.py layout, the world body positions used to score tracking, and the parts the
skill encoder's target features need.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from insactor.datasets.deepmimic import Clip
from insactor.robot import RobotConfig
from insactor.sim.layout import RobotLayout
from insactor.sim.model import build_model, model_index
from insactor.sim.rotations import heading_angle, quat_conj, quat_mul, quat_normalize, quat_to_mat, rotate, yaw_quat
from insactor.sim.standing import size_scale
from insactor.sim.state import heading_to_world, state_from_data, state_to_qpos_qvel


@dataclass(frozen=True)
class ReferenceMotion:
    """One reference trajectory at the control rate (T frames)."""

    name: str
    qpos: np.ndarray
    qvel: np.ndarray
    states: np.ndarray
    world_body_pos: np.ndarray

    @property
    def frames(self) -> int:
        return len(self.qpos)


def extend_loop(clip: Clip, min_seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """qpos/qvel of a looping clip repeated until it lasts `min_seconds`, each cycle continuing from
    where the last one ended (root position and heading carried over)."""
    period = clip.frames - 1
    cycles = max(1, int(np.ceil(min_seconds * clip.fps / period)))
    first, last = clip.qpos[0], clip.qpos[period]
    turn = quat_normalize(quat_mul(yaw_quat(heading_angle(last[3:7])), quat_conj(yaw_quat(heading_angle(first[3:7])))))
    qpos_parts, qvel_parts = [], []
    shift = np.zeros(3)
    rot = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(cycles):
        q = clip.qpos[:period].copy()
        v = clip.qvel[:period].copy()
        rel = q[:, 0:3] - first[0:3] * np.array([1.0, 1.0, 0.0])
        q[:, 0:3] = rotate(np.broadcast_to(rot, (period, 4)), rel) + shift
        q[:, 3:7] = quat_normalize(quat_mul(np.broadcast_to(rot, (period, 4)), q[:, 3:7]))
        v[:, 0:3] = rotate(np.broadcast_to(rot, (period, 4)), v[:, 0:3])
        qpos_parts.append(q)
        qvel_parts.append(v)
        step = rotate(rot, (last[0:3] - first[0:3]) * np.array([1.0, 1.0, 0.0]))
        shift = shift + step
        rot = quat_normalize(quat_mul(turn, rot))
    return np.concatenate(qpos_parts), np.concatenate(qvel_parts)


def reference_from_qpos(name: str, qpos: np.ndarray, qvel: np.ndarray, robot: RobotConfig,
                        model: mujoco.MjModel | None = None) -> ReferenceMotion:
    """Kinematic playback of joint trajectories into states and world body positions."""
    model = model if model is not None else build_model(robot)
    index = model_index(model, robot)
    data = mujoco.MjData(model)
    states, world = [], []
    for q, v in zip(qpos, qvel):
        data.qpos[: len(q)] = q
        data.qvel[: len(v)] = v
        mujoco.mj_forward(model, data)
        states.append(state_from_data(model, data, index))
        world.append(data.xpos[index.body_ids].copy())
    return ReferenceMotion(name=name, qpos=qpos.copy(), qvel=qvel.copy(), states=np.asarray(states),
                           world_body_pos=np.asarray(world))


def reference_from_states(name: str, states: np.ndarray, robot: RobotConfig,
                          model: mujoco.MjModel | None = None) -> ReferenceMotion:
    """A reference from character states that need not be physically consistent (a diffused plan).

    Joint coordinates are the nearest configuration of each frame (sim/state.py); world body
    positions are the plan's own, not those of the joint configuration."""
    model = model if model is not None else build_model(robot)
    index = model_index(model, robot)
    layout = index.layout.state
    joints = [state_to_qpos_qvel(model, index, s) for s in states]
    parts = layout.split(states)
    world_pos, _, _, _ = heading_to_world(parts["root_pos"], parts["root_quat"], parts["body_pos"], parts["body_quat"],
                                          parts["body_linvel"], parts["body_angvel"])
    return ReferenceMotion(name=name, qpos=np.asarray([j[0][: index.layout.nq] for j in joints]),
                           qvel=np.asarray([j[1][: index.layout.nv] for j in joints]), states=np.asarray(states, dtype=float),
                           world_body_pos=world_pos)


def reference_from_clip(clip: Clip, robot: RobotConfig, min_loop_seconds: float = 10.0,
                        model: mujoco.MjModel | None = None) -> ReferenceMotion:
    """The clip as a reference; looping clips are extended to at least `min_loop_seconds`."""
    if clip.loop:
        qpos, qvel = extend_loop(clip, min_loop_seconds)
    else:
        qpos, qvel = clip.qpos, clip.qvel
    return reference_from_qpos(clip.name, qpos, qvel, robot, model)


@dataclass
class TargetParts:
    """Per-frame pieces of a reference (clip or plan) that the skill target features are made of."""

    xy: np.ndarray
    yaw: np.ndarray
    body_pos: np.ndarray
    body_quat: np.ndarray
    root_linvel: np.ndarray
    root_angvel: np.ndarray
    hinges: np.ndarray

    @classmethod
    def of(cls, ref: ReferenceMotion, layout: RobotLayout) -> "TargetParts":
        """The parts of a reference's frames for the robot of `layout`."""
        return cls.from_states(ref.states, ref.qpos[:, layout.hinge_qpos], layout.state)

    @classmethod
    def from_states(cls, states: np.ndarray, hinges: np.ndarray, layout) -> "TargetParts":
        """The parts of states (T, dim) whose hinge angles (T, joints) are known."""
        parts = layout.split(np.asarray(states, dtype=float))
        return cls(
            xy=parts["root_pos"][:, :2].copy(),
            yaw=heading_angle(parts["root_quat"]),
            body_pos=parts["body_pos"].copy(),
            body_quat=parts["body_quat"].copy(),
            root_linvel=parts["body_linvel"][:, 0].copy(),
            root_angvel=parts["body_angvel"][:, 0].copy(),
            hinges=np.asarray(hinges, dtype=float).copy(),
        )

    @property
    def frames(self) -> int:
        """Number of frames."""
        return len(self.xy)


FALL_PELVIS_DROP_M = 0.3
"""Tracking counts as a fall when the pelvis is this much lower than the reference's pelvis (the
character's metres, times the robot's `sim.standing.size_scale`) ..."""

FALL_TORSO_DEVIATION_RAD = 1.0
"""... or the torso's up axis is this far from the reference torso's up axis."""


def fell_off_reference(world, ref: ReferenceMotion, frame: int) -> bool:
    """Whether the simulated character has fallen relative to the reference frame it tracks.

    Relative, not absolute, so motions that lean far (a kick, a spin) or go low on purpose are
    not falls while the character does the same."""
    index = world.index
    pelvis_drop = (ref.world_body_pos[frame, 0, 2] - world.data.xpos[index.root_body, 2]) / size_scale(world.robot)
    torso = int(np.nonzero(index.body_ids == index.torso_body)[0][0])
    parts = world.layout.state.split(ref.states[frame])
    heading = yaw_quat(heading_angle(parts["root_quat"]))
    ref_up = quat_to_mat(quat_mul(heading, parts["body_quat"][torso]))[:, 2]
    sim_up = world.data.xmat[index.torso_body].reshape(3, 3)[:, 2]
    deviation = float(np.arccos(np.clip(ref_up @ sim_up, -1.0, 1.0)))
    return bool(pelvis_drop > FALL_PELVIS_DROP_M or deviation > FALL_TORSO_DEVIATION_RAD)
