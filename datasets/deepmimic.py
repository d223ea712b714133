"""The 20 DeepMimic motion clips that pybullet ships, imported into the humanoid's joint space.

A DeepMimic frame is `[dt, root pos 3, root quat 4 (w x y z), chest quat, neck quat, right hip
quat, right knee angle, right ankle quat, right shoulder quat, right elbow angle, left hip quat,
left knee angle, left ankle quat, left shoulder quat, left elbow angle]`, y up, x forward, metres,
joint rotations relative to the parent. Import: y-up to z-up, resample to the control rate (slerp),
each joint rotation to the model's hinges, a floor offset so the lowest point of the clip touches
the floor, and velocities by central finite differences.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from insactor.errors import ConfigError, UserError
from insactor.robot import RobotConfig, load_robot
from insactor.sim.model import build_model, model_index
from insactor.sim.rotations import hinge_angles_continuous, quat_conj, quat_mul, quat_normalize, quat_slerp, quat_to_mat, quat_to_rotvec
from insactor.sim.state import state_from_data

Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
"""Maps DeepMimic's (x forward, y up, z right) to insactor's (x forward, y left, z up)."""

CLIP_FILES = {
    **{
        f"humanoid3d_{n}": f"humanoid3d_{n}.txt"
        for n in (
            "walk", "run", "jump", "kick", "punch", "spin", "spinkick", "backflip", "cartwheel", "crawl",
            "roll", "dance_a", "dance_b", "getup_faceup", "getup_facedown",
        )
    },
    **{f"walker_{n}": f"walker/{n}.txt" for n in ("0walk_forward", "turn_left0", "turn_left1", "turn_right0", "turn_right1")},
}
"""Clip name -> file under pybullet_data/data/motions."""

FRAME_FIELDS = (
    ("chest", 4), ("neck", 4), ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4),
    ("right_shoulder", 4), ("right_elbow", 1), ("left_hip", 4), ("left_knee", 1), ("left_ankle", 4),
    ("left_shoulder", 4), ("left_elbow", 1),
)
"""DeepMimic joints after dt, root position and root rotation, with their sizes."""

JOINT_BODY = {
    "chest": "chest", "neck": "head", "right_hip": "right_thigh", "right_knee": "right_shin",
    "right_ankle": "right_foot", "right_shoulder": "right_upper_arm", "right_elbow": "right_forearm",
    "left_hip": "left_thigh", "left_knee": "left_shin", "left_ankle": "left_foot",
    "left_shoulder": "left_upper_arm", "left_elbow": "left_forearm",
}
"""DeepMimic joint -> the humanoid body it moves."""

KNEE_ELBOW_AXIS_Y_UP = np.array([0.0, 0.0, 1.0])
"""Axis of DeepMimic's revolute joints (knees, elbows) in its y-up frame."""


@dataclass(frozen=True)
class Clip:
    """A reference motion in the model's joint space at a fixed rate."""

    name: str
    fps: float
    qpos: np.ndarray
    qvel: np.ndarray
    loop: bool
    source_fps: float

    @property
    def frames(self) -> int:
        return len(self.qpos)

    @property
    def duration_s(self) -> float:
        return (self.frames - 1) / self.fps


def motions_dir() -> Path:
    """pybullet_data's motion folder; a UserError tells how to install it when it is missing."""
    try:
        import pybullet_data
    except ImportError:
        raise UserError("the DeepMimic clips come from pybullet: pip install 'insactor[data]'") from None
    return Path(pybullet_data.getDataPath()) / "data" / "motions"


def read_deepmimic(path: Path) -> tuple[np.ndarray, bool]:
    """Frames (N, 44) and loop flag of a DeepMimic motion file."""
    try:
        raw = json.loads(path.read_text())
        frames = np.asarray(raw["Frames"], dtype=float)
    except (OSError, ValueError, KeyError) as exc:
        raise UserError(f"{path}: not a DeepMimic motion file ({exc})") from None
    if frames.ndim != 2 or frames.shape[1] != 44 or len(frames) < 2:
        raise UserError(f"{path}: Frames: expected N >= 2 rows of 44 numbers, got shape {frames.shape}")
    return frames, raw.get("Loop", "none") == "wrap"


def _to_z_up_quat(q: np.ndarray) -> np.ndarray:
    """A y-up rotation quaternion expressed in the z-up frame (C R C^T)."""
    v = q[..., 1:] @ Y_UP_TO_Z_UP.T
    return quat_normalize(np.concatenate([q[..., :1], v], axis=-1))


def _resample(frames: np.ndarray, fps: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Root positions and per-joint quaternions (z up) at `fps`, interpolated from the frames."""
    times = np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])
    out_t = np.arange(0.0, times[-1] + 1e-9, 1.0 / fps)
    seg = np.clip(np.searchsorted(times, out_t, side="right") - 1, 0, len(times) - 2)
    u = np.clip((out_t - times[seg]) / np.maximum(times[seg + 1] - times[seg], 1e-9), 0.0, 1.0)
    root_pos = frames[:, 1:4] @ Y_UP_TO_Z_UP.T
    pos = root_pos[seg] * (1 - u[:, None]) + root_pos[seg + 1] * u[:, None]
    rots: dict[str, np.ndarray] = {}
    col = 8
    quats = {"root": _to_z_up_quat(frames[:, 4:8])}
    for joint, size in FRAME_FIELDS:
        if size == 4:
            quats[joint] = _to_z_up_quat(frames[:, col : col + 4])
        else:
            half = frames[:, col] / 2.0
            axis = Y_UP_TO_Z_UP @ KNEE_ELBOW_AXIS_Y_UP
            quats[joint] = np.concatenate([np.cos(half)[:, None], np.sin(half)[:, None] * axis], axis=1)
        col += size
    for joint, q in quats.items():
        rots[joint] = quat_slerp(q[seg], q[seg + 1], u)
    return pos, rots


def _lowest_point(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Height of the lowest point of any robot geom (the floor plane excluded)."""
    low = np.inf
    for g in range(model.ngeom):
        if model.geom_bodyid[g] == 0:
            continue
        size = model.geom_size[g]
        z = data.geom_xpos[g, 2]
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            low = min(low, z - size[0])
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = abs(data.geom_xmat[g].reshape(3, 3)[2, 2]) * size[1]
            low = min(low, z - half - size[0])
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            rot = data.geom_xmat[g].reshape(3, 3)
            low = min(low, z - np.abs(rot[2]) @ size)
    return float(low)


def _central_difference(x: np.ndarray, dt_s: float, loop: bool) -> np.ndarray:
    """Time derivative by central differences (one-sided at the ends unless the clip loops)."""
    if loop:
        nxt, prv = np.roll(x, -1, axis=0), np.roll(x, 1, axis=0)
        return (nxt - prv) / (2 * dt_s)
    return np.gradient(x, dt_s, axis=0)


def import_clip(name: str, robot: RobotConfig | None = None, path: Path | None = None) -> Clip:
    """Import one DeepMimic clip (by name from pybullet_data, or from `path`) at the robot's control
    rate; for a robot with a `[retarget]` table (not the clips' character), the character's clip
    retargeted onto it (planners/retarget.py)."""
    robot = robot or load_robot()
    if path is None:
        if name not in CLIP_FILES:
            raise UserError(f"unknown clip {name!r}; known clips: {', '.join(CLIP_FILES)}")
        path = motions_dir() / CLIP_FILES[name]
    if robot.retarget is not None:
        return _retargeted_clip(name, robot, path)
    frames, loop = read_deepmimic(path)
    model = _cached_model(robot)
    _check_clip_joints(model, robot)
    index = model_index(model, robot)
    fps = robot.control_hz
    root_pos, rots = _resample(frames, fps)
    n = len(root_pos)
    qpos = np.tile(model.qpos0, (n, 1))
    qpos[:, 0:3] = root_pos
    qpos[:, 3:7] = rots["root"]
    for joint, body_name in JOINT_BODY.items():
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
        first, njnt = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        axes = model.jnt_axis[first : first + njnt]
        adr = int(model.jnt_qposadr[first])
        qpos[:, adr : adr + njnt] = hinge_angles_continuous(quat_to_mat(rots[joint]), axes)
    data = mujoco.MjData(model)
    lowest = np.inf
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        lowest = min(lowest, _lowest_point(model, data))
    qpos[:, 2] -= lowest
    return Clip(name=name, fps=fps, qpos=qpos, qvel=_qvel_of(qpos, fps, robot), loop=loop,
                source_fps=1.0 / float(np.median(frames[:-1, 0])))


def _qvel_of(qpos: np.ndarray, fps: float, robot: RobotConfig) -> np.ndarray:
    """Joint velocities (T, nv) of a clip's coordinates at `fps`, by central finite differences
    (one-sided at the ends): the root's world-frame linear and body-frame angular velocity, the hinges'."""
    model = _cached_model(robot)
    index = model_index(model, robot)
    n = len(qpos)
    qvel = np.zeros((n, model.nv))
    dt_s = 1.0 / fps
    root_jnt = int(model.body_jntadr[index.root_body])
    va = int(model.jnt_dofadr[root_jnt])
    qvel[:, va : va + 3] = _central_difference(qpos[:, 0:3], dt_s, loop=False)
    quats = qpos[:, 3:7]
    nxt = np.concatenate([quats[1:], quats[-1:]])
    prv = np.concatenate([quats[:1], quats[:-1]])
    span = np.full(n, 2.0)
    span[0] = span[-1] = 1.0
    local = quat_to_rotvec(quat_mul(quat_conj(prv), nxt))
    qvel[:, va + 3 : va + 6] = local / (span[:, None] * dt_s)
    qvel[:, index.qvel_adr] = _central_difference(qpos[:, index.qpos_adr], dt_s, loop=False)
    return qvel


def _retargeted_clip(name: str, robot: RobotConfig, path: Path) -> Clip:
    """The clip of the robot's `[retarget]` character, retargeted onto `robot` at its control rate."""
    retargeter = _cached_retargeter(robot)
    character_clip = import_clip(name, retargeter.character, path)
    plan = retargeter.resampled(retargeter.retarget(clip_states(character_clip, retargeter.character), character_clip.fps),
                                robot.control_hz)
    return Clip(name=name, fps=robot.control_hz, qpos=plan.qpos, qvel=_qvel_of(plan.qpos, robot.control_hz, robot),
                loop=character_clip.loop, source_fps=character_clip.source_fps)


def _check_clip_joints(model: mujoco.MjModel, robot: RobotConfig) -> None:
    """ConfigError unless each body a DeepMimic joint moves has its hinges: three for a ball joint, one for a knee or elbow."""
    for joint, size in FRAME_FIELDS:
        body = JOINT_BODY[joint]
        body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        hinges = int(model.body_jntnum[body_id]) if body_id >= 0 else 0
        needed = 3 if size == 4 else 1
        if hinges != needed:
            raise ConfigError(robot.path, "joints", f"body {body!r} has {hinges} hinge(s), DeepMimic's {joint} needs {needed}: "
                                                    "the clips drive every joint of the humanoid")


_MODELS: dict[Path, mujoco.MjModel] = {}
_RETARGETERS: dict[Path, object] = {}


def _cached_model(robot: RobotConfig) -> mujoco.MjModel:
    """One compiled model per robot config file (clip import builds many frames on it)."""
    if robot.path not in _MODELS:
        _MODELS[robot.path] = build_model(robot)
    return _MODELS[robot.path]


def _cached_retargeter(robot: RobotConfig):
    """One planners.retarget.Retargeter per robot config file (it compiles both characters' models)."""
    from insactor.planners.retarget import Retargeter

    if robot.path not in _RETARGETERS:
        _RETARGETERS[robot.path] = Retargeter(robot, _cached_model(robot))
    return _RETARGETERS[robot.path]


def load_clips(robot: RobotConfig | None = None) -> dict[str, Clip]:
    """All 20 DeepMimic clips, imported for `robot` (default: the built-in humanoid)."""
    robot = robot or load_robot()
    return {name: import_clip(name, robot) for name in CLIP_FILES}


def clip_states(clip: Clip, robot: RobotConfig | None = None) -> np.ndarray:
    """The clip as (T, dim) character states in the sim/state.py layout (kinematic playback)."""
    robot = robot or load_robot()
    model = _cached_model(robot)
    index = model_index(model, robot)
    data = mujoco.MjData(model)
    states = []
    for q, v in zip(clip.qpos, clip.qvel):
        data.qpos[:] = q
        data.qvel[:] = v
        mujoco.mj_forward(model, data)
        states.append(state_from_data(model, data, index))
    return np.asarray(states)
