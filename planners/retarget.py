"""Retargeting: a plan of the planner's character becomes the same motion on another robot.

The planner plans for one character (the DeepMimic humanoid); a robot config with a `[retarget]`
table (`insactor.robot.RetargetConfig`) says how its plans map onto that robot. Every frame:

1. **Key points.** Each `[[retarget.key_points]]` entry pairs a point on a character body with a
   point on a robot body. Positions are scaled about the plan's start on the floor (its first
   frame's root x, y at height 0) by the leg-length ratio `scale`: by default the robot's standing
   height of its hip body over the character's (for the OP3 the point where its hip yaw, roll and
   pitch axes meet, 0.2163 m, over the humanoid's hip joint, 0.8814 m: 0.245). So heights scale from
   the floor and the root path by the same ratio as the steps. Both characters' standing poses
   (`sim.standing`) calibrate the map: each key point's offset from the scaled character point,
   in the character body's frame, and its orientation offset are those of the two standing poses,
   so the character's standing pose maps onto the robot's exactly. A "limb" key point (arms)
   matches a direction instead: the robot's segment from `robot_from`'s origin to the point keeps
   its own length and points along the character's segment from `character_from`'s origin to its
   point plus the difference of the two segments' standing directions (unit vectors in the
   heading frame, less than 60 deg apart so that the sum never vanishes). A twist of the
   character's arm about itself does not swing the robot's.
2. **Feet.** The key points on the robot's `foot_bodies` follow the character's feet, which are in
   contact while the lowest corner of their box is below `kinematics.CONTACT_HEIGHT_M` and moves
   slower than `contact_max_speed_m_s`. In the air the robot's foot tilts (turns away from flat)
   by `foot_tilt_scale` of the character foot's tilt (a robot's feet may be far longer than the
   character's scaled: the OP3's are three times as long, and a heel-to-toe roll would drag its
   toes through the floor). Through each contact it is held flat on the floor where the character's
   foot stands on average, turned by its mean heading; over `blend_frames` frames either side it
   eases between that and the free target; a foot whose box would go through the floor is raised
   out of it.
3. **Inverse kinematics.** Damped least squares (Levenberg-Marquardt) on the robot's kinematic tree,
   read from its MuJoCo model, for all frames at once: the root's six degrees of freedom and every
   hinge, the key points' position and orientation residuals weighted by `position_weight` (per m)
   and `orientation_weight` (per rad), at most `ik_iterations` steps from the standing pose (the
   root at its key point's target), each clipped to the joints' `range_rad`. The hinges fall into
   blocks no key point couples (legs, arms, head): a step solves each block and the root's 6 x 6
   Schur complement. A frame whose step moves nothing by more than IK_CONVERGED takes no more.
4. **States.** Body poses from the solved joints, in the robot's own state layout (sim/state.py);
   velocities by central finite differences (one-sided at the ends).

Numpy and MuJoCo only (no torch): it runs where the planner runs.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from insactor.errors import ConfigError, UserError
from insactor.planners.kinematics import CONTACT_HEIGHT_M, lowest_corner_steps, model_foot_boxes
from insactor.planners.motion import move_on_floor, resample
from insactor.robot import KeyPointConfig, RobotConfig, load_robot
from insactor.sim.model import ModelIndex, build_model, model_index
from insactor.sim.rotations import axis_angle_to_quat, heading_angle, mat_to_quat, quat_conj, quat_mul, quat_to_mat, quat_to_rotvec, rotate, yaw_quat
from insactor.sim.standing import size_scale, standing_qpos, standing_state
from insactor.sim.state import StateLayout, heading_to_world, world_to_heading

ROOT_DOF = 6
"""The root's degrees of freedom in the inverse kinematics: translation, then rotation (world frame)."""
LIMIT_TOLERANCE_RAD = 1e-9
"""A hinge this close to a limit counts as having hit it."""
IK_CONVERGED = 1e-5
"""A frame whose IK step moves no coordinate by more than this (m or rad) is solved: later steps leave it."""


@dataclass(frozen=True)
class RetargetedPlan:
    """A plan on the robot: `states` (T, dim) in the robot's layout and `qpos` (T, nq) at `fps`;
    `contact` (T, feet) where the character's foot is in contact (the robot's is held); the IK's
    residual per key point, `position_error_m` and `orientation_error_rad` (T, key points; NaN
    where the key point matches no position or no orientation); `limit_margin_rad` (T, joints), each
    hinge's distance to its nearer limit; `latency_ms`, the time retargeting took."""

    states: np.ndarray
    qpos: np.ndarray
    fps: float
    contact: np.ndarray
    position_error_m: np.ndarray
    orientation_error_rad: np.ndarray
    limit_margin_rad: np.ndarray
    latency_ms: float

    @property
    def at_limit(self) -> np.ndarray:
        """(T, joints) whether the hinge sits on a limit (where the IK clipped it)."""
        return self.limit_margin_rad <= LIMIT_TOLERANCE_RAD


@dataclass(frozen=True)
class _Poses:
    """World poses of bodies over frames: positions (T, B, 3) and rotation matrices (T, B, 3, 3)."""

    pos: np.ndarray
    rot: np.ndarray


class KinematicTree:
    """Forward kinematics and hinge Jacobians of a robot's bodies (layout order, root first) for
    many frames at once, from its MuJoCo model: each body's offset from its parent and its hinges
    (at its origin, applied in order). Bodies at the same depth are computed together."""

    def __init__(self, model: mujoco.MjModel, index: ModelIndex):
        ids = [int(b) for b in index.body_ids]
        slot = {b: k for k, b in enumerate(ids)}
        self.parent = np.array([-1] + [slot[int(model.body_parentid[b])] for b in ids[1:]])
        self.local_pos = model.body_pos[ids].copy()
        self.local_rot = quat_to_mat(model.body_quat[ids])
        joint_of_hinge = [int(j) for j in index.joint_ids]
        if np.any(model.jnt_pos[joint_of_hinge] != 0):
            raise ValueError("the kinematic tree takes hinges at their body's origin only")
        self.hinge_body = np.array([slot[int(model.jnt_bodyid[j])] for j in joint_of_hinge], dtype=int)
        self.axis = model.jnt_axis[joint_of_hinge].copy()
        self.moves = np.zeros((len(ids), len(joint_of_hinge)), dtype=bool)
        """(bodies, hinges): whether the hinge moves the body (lies on its chain from the root)."""
        depth = np.zeros(len(ids), dtype=int)
        for k in range(1, len(ids)):
            depth[k] = depth[self.parent[k]] + 1
        for k in range(len(ids)):
            b = k
            while b >= 0:
                self.moves[k, self.hinge_body == b] = True
                b = self.parent[b]
        self._levels = []
        for d in range(1, int(depth.max()) + 1 if len(ids) > 1 else 1):
            bodies = np.flatnonzero(depth == d)
            order = [np.flatnonzero(self.hinge_body == b) for b in bodies]
            slots = [(np.array([i for i, o in enumerate(order) if len(o) > s]),
                      np.array([o[s] for o in order if len(o) > s], dtype=int)) for s in range(max(len(o) for o in order))]
            turned = not np.allclose(self.local_rot[bodies], np.eye(3), atol=1e-12)
            self._levels.append((bodies, self.parent[bodies], slots, turned))

    @property
    def n_hinges(self) -> int:
        """Number of hinges."""
        return len(self.axis)

    def forward(self, root_pos: np.ndarray, root_rot: np.ndarray, hinges: np.ndarray) -> tuple[_Poses, np.ndarray, np.ndarray]:
        """World body poses, and each hinge's world axis and anchor (T, hinges, 3), of root positions
        (T, 3), root rotation matrices (T, 3, 3) and hinge angles (T, hinges)."""
        n, b = len(hinges), len(self.parent)
        turns = quat_to_mat(axis_angle_to_quat(self.axis, hinges))
        pos, rot = np.empty((n, b, 3)), np.empty((n, b, 3, 3))
        axes, anchors = np.empty((n, self.n_hinges, 3)), np.empty((n, self.n_hinges, 3))
        pos[:, 0], rot[:, 0] = root_pos, root_rot
        for bodies, parents, slots, turned in self._levels:
            parent_rot = rot[:, parents]
            pos[:, bodies] = pos[:, parents] + (parent_rot @ self.local_pos[bodies][..., None])[..., 0]
            frame = parent_rot @ self.local_rot[bodies] if turned else parent_rot
            for members, hinge in slots:
                axes[:, hinge] = (frame[:, members] @ self.axis[hinge][..., None])[..., 0]
                anchors[:, hinge] = pos[:, bodies[members]]
                frame[:, members] = frame[:, members] @ turns[:, hinge]
            rot[:, bodies] = frame
        return _Poses(pos, rot), axes, anchors

    def rotation_jacobian(self, bodies: np.ndarray, axes: np.ndarray) -> np.ndarray:
        """(T, K, 3, 6 + hinges): how `bodies` (K,) turn (world rotation vectors) with the root and each hinge."""
        jac = np.zeros((len(axes), len(bodies), 3, ROOT_DOF + self.n_hinges))
        jac[..., 3:6] = np.eye(3)
        jac[..., ROOT_DOF:] = np.swapaxes(axes[:, None] * self.moves[bodies][None, :, :, None], -1, -2)
        return jac


def _skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices (..., 3, 3) of vectors (..., 3): skew(a) @ b = a x b."""
    x, y, z = np.moveaxis(v, -1, 0)
    zero = np.zeros_like(x)
    return np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], -2)


def _rotation_of_rotvec(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors (..., 3)."""
    angle = np.linalg.norm(v, axis=-1)
    axis = v / np.where(angle > 0, angle, 1.0)[..., None]
    return quat_to_mat(axis_angle_to_quat(axis, angle))


def _yaw_matrix(yaw: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of turns by `yaw` (rad) about the world z axis."""
    return quat_to_mat(yaw_quat(yaw))


def _rotvec_of(rot: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of rotation matrices (..., 3, 3)."""
    return quat_to_rotvec(mat_to_quat(rot))


def world_poses(states: np.ndarray, layout: StateLayout) -> _Poses:
    """World positions and rotations of every body of states (T, dim) in `layout`."""
    parts = layout.split(np.asarray(states, dtype=float))
    pos, quat, _, _ = heading_to_world(parts["root_pos"], parts["root_quat"], parts["body_pos"], parts["body_quat"],
                                       parts["body_linvel"], parts["body_angvel"])
    return _Poses(pos, quat_to_mat(quat))


@dataclass(frozen=True)
class _KeyPoint:
    """A key point resolved against both models, with its standing-pose calibration."""

    config: KeyPointConfig
    character_body: int
    robot_body: int
    character_from: int
    robot_from: int
    offset_in_character_m: np.ndarray
    """pose/position: the robot point's offset from the scaled character point, in the character body's frame."""
    rotation_from_character: np.ndarray
    """pose/orientation: the robot body's rotation relative to the character body's, standing."""
    segment_length_m: float
    """limb: the length of the robot's segment."""
    direction_offset: np.ndarray
    """limb: the robot segment's standing direction less the character segment's (unit vectors,
    in the heading frame; shorter than 1)."""

    @property
    def positional(self) -> bool:
        return self.config.match in ("pose", "position", "limb")

    @property
    def oriented(self) -> bool:
        return self.config.match in ("pose", "orientation")


@dataclass(frozen=True)
class _Tasks:
    """The key points as the inverse kinematics' arrays: the positional ones (key index, robot body,
    offset on it, weight, whether a limb and the body its segment starts from) and the oriented ones."""

    pos_keys: np.ndarray
    pos_bodies: np.ndarray
    pos_offsets: np.ndarray
    pos_weight: np.ndarray
    limb: np.ndarray
    from_bodies: np.ndarray
    rot_keys: np.ndarray
    rot_bodies: np.ndarray
    rot_weight: np.ndarray
    pair_point: np.ndarray
    pair_hinge: np.ndarray
    pair_segment: np.ndarray
    """(point, hinge) pairs where the hinge moves the positional key point, and whether it moves
    the limb's start too (it then turns the segment as a whole)."""

    @classmethod
    def of(cls, key_points: tuple[_KeyPoint, ...], tree: KinematicTree) -> "_Tasks":
        """The arrays of resolved key points on `tree`."""
        pos = [i for i, k in enumerate(key_points) if k.positional]
        rot = [i for i, k in enumerate(key_points) if k.oriented]
        limb = np.array([key_points[i].config.match == "limb" for i in pos], dtype=bool)
        pairs = [(p, h, bool(key_points[i].robot_from >= 0 and tree.moves[key_points[i].robot_from, h]))
                 for p, i in enumerate(pos) for h in np.flatnonzero(tree.moves[key_points[i].robot_body])]
        point, hinge, segment = (np.array(c) for c in zip(*pairs)) if pairs else (np.zeros(0, int),) * 3
        return cls(
            pos_keys=np.array(pos, dtype=int),
            pos_bodies=np.array([key_points[i].robot_body for i in pos], dtype=int),
            pos_offsets=np.array([key_points[i].config.robot_offset_m for i in pos], dtype=float).reshape(-1, 3),
            pos_weight=np.array([key_points[i].config.position_weight for i in pos]),
            limb=limb,
            from_bodies=np.array([key_points[i].robot_from for i in pos], dtype=int)[limb],
            rot_keys=np.array(rot, dtype=int),
            rot_bodies=np.array([key_points[i].robot_body for i in rot], dtype=int),
            rot_weight=np.array([key_points[i].config.orientation_weight for i in rot]),
            pair_point=point.astype(int),
            pair_hinge=hinge.astype(int),
            pair_segment=segment.astype(bool),
        )

    def from_pos(self, poses: _Poses) -> np.ndarray:
        """(T, positional key points, 3): where each limb's segment starts (zero for the others)."""
        out = np.zeros((len(poses.pos), len(self.pos_keys), 3))
        out[:, self.limb] = poses.pos[:, self.from_bodies]
        return out


class Retargeter:
    """Maps plans of the planner's character onto `robot` by its `[retarget]` table (module docstring)."""

    def __init__(self, robot: RobotConfig, model: mujoco.MjModel | None = None):
        if robot.retarget is None:
            raise UserError(f"{robot.path}: the robot config has no [retarget] table: plans cannot be retargeted to it")
        self.robot = robot
        self.config = config = robot.retarget
        self.character = load_robot(config.character_path)
        self.character_model = build_model(self.character)
        self.character_index = model_index(self.character_model, self.character)
        self.character_layout = self.character_index.layout.state
        self.model = model if model is not None else build_model(robot)
        self.index = model_index(self.model, robot)
        self.layout = self.index.layout.state
        self.tree = KinematicTree(self.model, self.index)
        self.lower_rad = np.array([j.range_rad[0] for j in robot.joints])
        self.upper_rad = np.array([j.range_rad[1] for j in robot.joints])
        self.standing_qpos = standing_qpos(robot)
        self.standing = self._robot_poses(self.standing_qpos[None])
        self.character_standing_state = standing_state(self.character, self.character_model)
        """The character's standing state (its state dim): the history of a plan that starts standing."""
        character_standing = world_poses(self.character_standing_state[None], self.character_layout)
        self.scale = size_scale(robot)
        self.key_points = tuple(self._key_point(i, k, character_standing) for i, k in enumerate(config.key_points))
        self._tasks = _Tasks.of(self.key_points, self.tree)
        self._blocks = _hinge_blocks(self.tree, self.key_points)
        self.feet = tuple(i for i, k in enumerate(self.key_points) if k.config.robot_body in robot.foot_bodies)
        self._check_feet()
        self.character_feet = model_foot_boxes(self.character_model, tuple(self.key_points[i].config.character_body for i in self.feet))
        self.robot_feet = dataclasses.replace(model_foot_boxes(self.model, robot.foot_bodies), contact_height_m=CONTACT_HEIGHT_M * self.scale)
        """The robot's foot boxes, for measuring its skating and floor penetration (`kinematics.kinematic_stats`),
        in contact below the character's contact height scaled."""
        self._foot_box_of = {i: self.robot_feet.corners_m[robot.foot_bodies.index(self.key_points[i].config.robot_body)]
                             for i in self.feet}

    # --- set-up --------------------------------------------------------------------------------

    def _robot_poses(self, qpos: np.ndarray) -> _Poses:
        root_rot = quat_to_mat(qpos[:, 3:7])
        poses, _, _ = self.tree.forward(qpos[:, :3], root_rot, qpos[:, self.index.layout.hinge_qpos])
        return poses

    def _body(self, owner: str, layout: StateLayout, name: str, field: str) -> int:
        if name not in layout.body_names:
            raise ConfigError(self.robot.path, field, f"no body {name!r} of the {owner} ({', '.join(layout.body_names)})")
        return layout.body_names.index(name)

    def _key_point(self, i: int, k: KeyPointConfig, character: _Poses) -> _KeyPoint:
        field = f"retarget.key_points[{i}]."
        cb = self._body("character", self.character_layout, k.character_body, field + "character_body")
        rb = self._body("robot", self.layout, k.robot_body, field + "robot_body")
        cf = self._body("character", self.character_layout, k.character_from, field + "character_from") if k.character_from else -1
        rf = self._body("robot", self.layout, k.robot_from, field + "robot_from") if k.robot_from else -1
        c_rot, r_rot = character.rot[0, cb], self.standing.rot[0, rb]
        c_point = character.pos[0, cb] + c_rot @ np.asarray(k.character_offset_m)
        r_point = self.standing.pos[0, rb] + r_rot @ np.asarray(k.robot_offset_m)
        length, offset = 0.0, np.zeros(3)
        if k.match == "limb":
            robot_segment = r_point - self.standing.pos[0, rf]
            character_segment = c_point - character.pos[0, cf]
            length = float(np.linalg.norm(robot_segment))
            offset = robot_segment / length - character_segment / np.linalg.norm(character_segment)
            if np.linalg.norm(offset) >= 1.0:
                apart = np.degrees(2 * np.arcsin(min(np.linalg.norm(offset) / 2, 1.0)))
                raise ConfigError(self.robot.path, field + "robot_from", f"{k.robot_from!r}: the robot's segment points {apart:.0f} deg "
                                  "from the character's standing; a limb needs less than 60")
        return _KeyPoint(k, cb, rb, cf, rf, c_rot.T @ (r_point - self.scale * c_point), c_rot.T @ r_rot, length, offset)

    def _check_feet(self) -> None:
        """Each robot foot has one pose key point on it, on a foot of the character."""
        for foot in self.robot.foot_bodies:
            on = [i for i in self.feet if self.key_points[i].config.robot_body == foot]
            if len(on) != 1:
                raise ConfigError(self.robot.path, "retarget.key_points",
                                  f"robot foot {foot!r} needs exactly one key point (it has {len(on)})")
            k = self.key_points[on[0]].config
            field = f"retarget.key_points[{on[0]}]"
            if k.match != "pose":
                raise ConfigError(self.robot.path, field + ".match", f"a key point on the robot foot {foot!r} must be 'pose', got {k.match!r}")
            if k.character_body not in self.character.foot_bodies:
                raise ConfigError(self.robot.path, field + ".character_body",
                                  f"{k.character_body!r} is no foot of the character ({', '.join(self.character.foot_bodies)})")

    # --- targets -------------------------------------------------------------------------------

    def contact(self, states: np.ndarray, fps: float) -> np.ndarray:
        """(T, feet) whether each character foot (in key-point order) is in contact: its box's lowest
        corner below the contact height, moving slower than `contact_max_speed_m_s` to the next frame
        or from the previous one."""
        now, nxt, down = lowest_corner_steps(states, self.character_layout, self.character_feet)
        still = down & (np.linalg.norm((nxt - now)[..., :2], axis=-1) * fps < self.config.contact_max_speed_m_s)
        out = np.zeros((len(states), len(self.feet)), dtype=bool)
        out[:-1] |= still
        out[1:] |= still
        return out

    def targets(self, states: np.ndarray, fps: float, origin_xy: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The key points' world targets for character states (T, dim): positions (T, K, 3; for a limb
        key point the segment vector), rotations (T, K, 3, 3) and the feet's contact (T, feet)."""
        states = np.asarray(states, dtype=float)
        poses = world_poses(states, self.character_layout)
        origin = np.zeros(3)
        origin[:2] = states[0, self.character_layout.root_pos][:2] if origin_xy is None else origin_xy
        n, k = len(states), len(self.key_points)
        pos, rot = np.zeros((n, k, 3)), np.tile(np.eye(3), (n, k, 1, 1))
        heading = yaw_quat(heading_angle(states[:, self.character_layout.root_quat]))
        for i, kp in enumerate(self.key_points):
            c_rot = poses.rot[:, kp.character_body]
            point = poses.pos[:, kp.character_body] + c_rot @ np.asarray(kp.config.character_offset_m)
            if kp.config.match == "limb":
                segment = point - poses.pos[:, kp.character_from]
                direction = segment / np.linalg.norm(segment, axis=-1, keepdims=True) + rotate(heading, kp.direction_offset)
                pos[:, i] = kp.segment_length_m * direction / np.linalg.norm(direction, axis=-1, keepdims=True)
                continue
            pos[:, i] = origin + self.scale * (point - origin) + c_rot @ kp.offset_in_character_m
            rot[:, i] = c_rot @ kp.rotation_from_character
        contact = self.contact(states, fps)
        for f, i in enumerate(self.feet):
            pos[:, i], rot[:, i] = self._foot_targets(pos[:, i], rot[:, i], contact[:, f], i)
        return pos, rot, contact

    def _foot_targets(self, pos: np.ndarray, rot: np.ndarray, contact: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        """A foot key point's targets: tilted by `foot_tilt_scale` of the character foot's tilt; held
        flat and still through each contact where the character's foot stands on average, turned
        by its mean heading; lowered onto the floor and flattened over the `blend_frames` frames
        either side, and moved to where it will stand over twice as many (smoothstep: so it
        is nearly there before it comes down, and in a short gap between two contacts it moves
        from one to the other); raised out of the floor."""
        kp = self.key_points[i]
        standing_rot = self.standing.rot[0, kp.robot_body]
        standing_height = self.standing.pos[0, kp.robot_body, 2] + (standing_rot @ np.asarray(kp.config.robot_offset_m))[2]
        yaw = heading_angle(mat_to_quat(rot @ standing_rot.T))
        runs = _merge_short_lifts(_runs(contact), self.config.min_step_frames)
        lower, anchors = _foot_placement(runs, len(pos), self.config.blend_frames)
        held_xy = np.array([pos[a:b, :2].mean(axis=0) for a, b in runs]).reshape(-1, 2)
        held_yaw = np.array([np.arctan2(np.sin(yaw[a:b]).mean(), np.cos(yaw[a:b]).mean()) for a, b in runs])
        out_pos = pos.copy()
        turn = np.zeros(len(pos))
        for run, weight in anchors:
            out_pos[:, :2] += weight[:, None] * (held_xy[run] - pos[:, :2])
            turn += weight * np.angle(np.exp(1j * (held_yaw[run] - yaw)))
        out_pos[:, 2] += lower * (standing_height - pos[:, 2])
        flat_now = _yaw_matrix(yaw) @ standing_rot
        untilt = _rotvec_of(flat_now @ np.swapaxes(rot, -1, -2)) * (1.0 - self.config.foot_tilt_scale)
        tilted = _rotation_of_rotvec(untilt) @ rot
        turned = _yaw_matrix(turn) @ tilted
        flat_held = _yaw_matrix(yaw + turn) @ standing_rot
        out_rot = _rotation_of_rotvec(_rotvec_of(flat_held @ np.swapaxes(turned, -1, -2)) * lower[:, None]) @ turned
        body_origin = out_pos - out_rot @ np.asarray(kp.config.robot_offset_m)
        lowest = (body_origin[:, None, :] + np.einsum("tij,cj->tci", out_rot, self._foot_box_of[i]))[..., 2].min(axis=1)
        out_pos[:, 2] += np.maximum(-lowest, 0.0)
        return out_pos, out_rot

    # --- inverse kinematics --------------------------------------------------------------------

    def solve(self, target_pos: np.ndarray, target_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Root positions (T, 3), root rotations (T, 3, 3) and hinge angles (T, hinges) that best
        reach the key points' targets, within the joints' ranges."""
        n = len(target_pos)
        hinges = np.tile(self.standing_qpos[self.index.layout.hinge_qpos], (n, 1))
        root_pos, root_rot = self._initial_root(target_pos, target_rot)
        eye = np.eye(ROOT_DOF + self.tree.n_hinges) * self.config.ik_damping
        active = np.arange(n)
        for _ in range(self.config.ik_iterations):
            poses, axes, anchors = self.tree.forward(root_pos[active], root_rot[active], hinges[active])
            jac, err = self._residuals(poses, axes, anchors, root_pos[active], target_pos[active], target_rot[active])
            jac_t = np.swapaxes(jac, 1, 2)
            step = self._solve_normal(jac_t @ jac + eye, jac_t @ err[..., None])
            root_pos[active] += step[:, :3]
            root_rot[active] = _rotation_of_rotvec(step[:, 3:6]) @ root_rot[active]
            hinges[active] = np.clip(hinges[active] + step[:, ROOT_DOF:], self.lower_rad, self.upper_rad)
            active = active[np.abs(step).max(axis=1) > IK_CONVERGED]
            if len(active) == 0:
                break
        return root_pos, root_rot, hinges

    def _solve_normal(self, a: np.ndarray, g: np.ndarray) -> np.ndarray:
        """The solution (T, n) of the normal equations a x = g ((T, n, n), (T, n, 1)) by the Schur
        complement of the root: the hinges fall into blocks that no key point couples (a leg, an
        arm, the head), so only each block and the root's 6 x 6 are solved, not the whole n x n."""
        r = slice(0, ROOT_DOF)
        schur, rhs = a[:, r, r].copy(), g[:, r].copy()
        solved = []
        for block in self._blocks:
            coupling = a[:, block, r]
            x = np.linalg.solve(a[:, block][:, :, block], np.concatenate([coupling, g[:, block]], axis=2))
            coupling_t = np.swapaxes(coupling, 1, 2)
            schur -= coupling_t @ x[..., :ROOT_DOF]
            rhs -= coupling_t @ x[..., ROOT_DOF:]
            solved.append(x)
        root = np.linalg.solve(schur, rhs)
        out = np.empty(g.shape[:2])
        out[:, r] = root[..., 0]
        for block, x in zip(self._blocks, solved):
            out[:, block] = (x[..., ROOT_DOF:] - x[..., :ROOT_DOF] @ root)[..., 0]
        return out

    def _initial_root(self, target_pos: np.ndarray, target_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The root where a pose key point on it puts it (else at its standing pose over the first
        key point's target)."""
        n = len(target_pos)
        for i, kp in enumerate(self.key_points):
            if kp.robot_body == 0 and kp.config.match == "pose":
                rot = target_rot[:, i]
                return target_pos[:, i] - rot @ np.asarray(kp.config.robot_offset_m), rot
        rot = np.tile(self.standing.rot[0, 0], (n, 1, 1))
        return target_pos[:, 0] - self.standing.pos[0, self.key_points[0].robot_body] + self.standing.pos[0, 0], rot

    def _residuals(self, poses: _Poses, axes: np.ndarray, anchors: np.ndarray, root_pos: np.ndarray,
                   target_pos: np.ndarray, target_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weighted Jacobian rows (T, m, 6 + hinges) and residuals (T, m) of every key point."""
        n, dof = len(root_pos), ROOT_DOF + self.tree.n_hinges
        t = self._tasks
        points = self._points(poses)
        jac_pos = self._position_jacobian(poses, points, root_pos, axes, anchors)
        err_pos = (target_pos[:, t.pos_keys] - points) * t.pos_weight[:, None]
        rot = poses.rot[:, t.rot_bodies]
        jac_rot = self.tree.rotation_jacobian(t.rot_bodies, axes)
        err_rot = _rotvec_of(target_rot[:, t.rot_keys] @ np.swapaxes(rot, -1, -2)) * t.rot_weight[:, None]
        jac = np.concatenate([(jac_pos * t.pos_weight[:, None, None]).reshape(n, -1, dof),
                              (jac_rot * t.rot_weight[:, None, None]).reshape(n, -1, dof)], axis=1)
        return jac, np.concatenate([err_pos.reshape(n, -1), err_rot.reshape(n, -1)], axis=1)

    def _position_jacobian(self, poses: _Poses, points: np.ndarray, root_pos: np.ndarray, axes: np.ndarray,
                           anchors: np.ndarray) -> np.ndarray:
        """(T, positional key points, 3, 6 + hinges): how the `_points` move with the root's
        translation and world rotation and with each hinge (world axes and anchors of `forward`); a
        limb's segment does not move with the root's translation."""
        t = self._tasks
        jac = np.zeros(points.shape + (ROOT_DOF + self.tree.n_hinges,))
        jac[:, ~t.limb, :, :3] = np.eye(3)
        lever = points.copy()
        lever[:, ~t.limb] -= root_pos[:, None]
        jac[..., 3:6] = -_skew(lever)
        world = points + t.from_pos(poses)
        arm = np.where(t.pair_segment[None, :, None], points[:, t.pair_point], world[:, t.pair_point] - anchors[:, t.pair_hinge])
        jac[:, t.pair_point, :, ROOT_DOF + t.pair_hinge] = np.swapaxes(np.cross(axes[:, t.pair_hinge], arm), 0, 1)
        return jac

    def _points(self, poses: _Poses) -> np.ndarray:
        """(T, positional key points, 3): the robot's key points in the world; for a limb key point
        its segment from `robot_from`'s origin."""
        t = self._tasks
        points = poses.pos[:, t.pos_bodies] + (poses.rot[:, t.pos_bodies] @ t.pos_offsets[..., None])[..., 0]
        return points - t.from_pos(poses)

    def errors(self, poses: _Poses, target_pos: np.ndarray, target_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unweighted position (m) and orientation (rad) residuals (T, K) of solved poses; NaN where
        a key point matches no position or no orientation."""
        t = self._tasks
        n, k = len(target_pos), len(self.key_points)
        pos_err, rot_err = np.full((n, k), np.nan), np.full((n, k), np.nan)
        pos_err[:, t.pos_keys] = np.linalg.norm(target_pos[:, t.pos_keys] - self._points(poses), axis=-1)
        rot = poses.rot[:, t.rot_bodies]
        rot_err[:, t.rot_keys] = np.linalg.norm(_rotvec_of(target_rot[:, t.rot_keys] @ np.swapaxes(rot, -1, -2)), axis=-1)
        return pos_err, rot_err

    # --- the whole stage -----------------------------------------------------------------------

    def retarget(self, states: np.ndarray, fps: float, origin_xy: np.ndarray | None = None) -> RetargetedPlan:
        """The robot's plan of character states (T, dim) at `fps`, scaled about `origin_xy` (default:
        the first frame's root x, y)."""
        t0 = time.perf_counter()
        states = np.asarray(states, dtype=float)
        if states.ndim != 2 or states.shape[1] != self.character_layout.dim or len(states) < 1:
            raise UserError(f"retargeting takes (frames, {self.character_layout.dim}) states of {self.character.name}, got shape {states.shape}")
        target_pos, target_rot, contact = self.targets(states, fps, origin_xy)
        root_pos, root_rot, hinges = self.solve(target_pos, target_rot)
        poses, _, _ = self.tree.forward(root_pos, root_rot, hinges)
        pos_err, rot_err = self.errors(poses, target_pos, target_rot)
        robot_states = self.states_of(poses, fps)
        qpos = np.concatenate([root_pos, robot_states[:, self.layout.root_quat], hinges], axis=1)
        margin = np.minimum(hinges - self.lower_rad, self.upper_rad - hinges)
        return RetargetedPlan(robot_states, qpos, fps, contact, pos_err, rot_err, margin, (time.perf_counter() - t0) * 1e3)

    def plan_waypoints(self, waypoints_xy: tuple[tuple[float, float], ...], root_xy: np.ndarray,
                       root_yaw: float) -> tuple[tuple[float, float], ...]:
        """World waypoints of a robot standing at `root_xy` (m) facing `root_yaw` (rad) as the
        character's waypoints for a plan that starts at the floor origin facing +x (`onto_robot`)."""
        turn = yaw_quat(np.asarray(-root_yaw))
        local = [rotate(turn, np.array([w[0] - root_xy[0], w[1] - root_xy[1], 0.0])) / self.scale for w in waypoints_xy]
        return tuple((float(w[0]), float(w[1])) for w in local)

    def onto_robot(self, states: np.ndarray, fps: float, root_xy: np.ndarray, root_yaw: float, rate_hz: float) -> RetargetedPlan:
        """A character plan that starts at the floor origin facing +x (one planned without history),
        retargeted, turned by `root_yaw` (rad) and moved to `root_xy` (m), where the robot stands,
        and resampled to `rate_hz` frames a second (the robot's control rate)."""
        plan = self.retarget(states, fps, origin_xy=np.zeros(2))
        t0 = time.perf_counter()
        moved = move_on_floor(plan.states, self.layout, root_yaw, root_xy)
        return self.resampled(dataclasses.replace(plan, states=moved, latency_ms=plan.latency_ms + (time.perf_counter() - t0) * 1e3),
                              rate_hz)

    def resampled(self, plan: RetargetedPlan, rate_hz: float) -> RetargetedPlan:
        """The robot plan at `rate_hz` frames a second: `states` interpolated (sim/state.py's
        resampling; the root comes from them), the hinges of `qpos` linearly, the per-frame figures
        of the nearest frame."""
        t0 = time.perf_counter()
        step = plan.fps / rate_hz
        n = len(plan.states)
        times = np.arange(0.0, n - 1 + 1e-9, step) if n > 1 else np.zeros(1)
        nearest = np.minimum(np.rint(times).astype(int), n - 1)
        states = resample(plan.states, self.layout, times, np.ones(len(times))) if n > 1 else plan.states
        hinge = self.index.layout.hinge_qpos
        hinges = np.stack([np.interp(times, np.arange(n), q) for q in plan.qpos[:, hinge].T], axis=1)
        margin = np.minimum(hinges - self.lower_rad, self.upper_rad - hinges)
        return RetargetedPlan(states, np.concatenate([states[:, self.layout.root_pos], states[:, self.layout.root_quat], hinges], axis=1),
                              rate_hz, plan.contact[nearest], plan.position_error_m[nearest], plan.orientation_error_rad[nearest], margin,
                              plan.latency_ms + (time.perf_counter() - t0) * 1e3)

    def states_of(self, poses: _Poses, fps: float) -> np.ndarray:
        """States (T, dim) in the robot's layout of world body poses over frames: velocities by
        central differences (one-sided at the ends; zero for a single frame)."""
        quat = mat_to_quat(poses.rot)
        n = len(quat)
        linvel, angvel = np.zeros_like(poses.pos), np.zeros_like(poses.pos)
        if n > 1:
            linvel = np.gradient(poses.pos, 1.0 / fps, axis=0)
            after = np.concatenate([quat[1:2], quat[2:], quat[-1:]])
            before = np.concatenate([quat[:1], quat[:-2], quat[-2:-1]])
            span = np.full(n, 2.0 / fps)
            span[[0, -1]] = 1.0 / fps
            angvel = quat_to_rotvec(quat_mul(after, quat_conj(before))) / span[:, None, None]
        root_pos, root_quat = poses.pos[:, 0], quat[:, 0]
        local = world_to_heading(root_pos, root_quat, poses.pos, quat, linvel, angvel)
        return self.layout.join(root_pos, root_quat, *local)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """3x^2 - 2x^3 of x in [0, 1]: 0 and 1 at the ends, flat at both."""
    return x * x * (3.0 - 2.0 * x)


def _foot_placement(runs: list[tuple[int, int]], n: int, blend: int) -> tuple[np.ndarray, list[tuple[int, np.ndarray]]]:
    """How a foot's targets follow its contacts (`runs`, (start, stop) each) over `n` frames: the
    weight (n,) of lowering it onto the floor (1 in contact, falling to 0 over `blend` frames either
    side, or by the middle of a shorter gap between two contacts), and per contact the weight (n,)
    of putting it where it stands then (1 in contact and for `blend` frames either side, then
    falling to 0 over `blend` more; across a gap too short for both, moving it from the one
    contact's place to the next's, smoothstep)."""
    frames = np.arange(n)
    lower = np.zeros(n)
    anchors = []
    reach = 2 * blend + 1
    for k, (start, stop) in enumerate(runs):
        distance = np.maximum(np.maximum(start - frames, frames - (stop - 1)), 0).astype(float)
        ramp = np.full(n, float(blend + 1))
        weight = np.clip(1.0 - (distance - blend) / (blend + 1), 0.0, 1.0)
        for gap in (np.arange(runs[k - 1][1], start) if k > 0 else None, np.arange(stop, runs[k + 1][0]) if k + 1 < len(runs) else None):
            if gap is None:
                continue
            ramp[gap] = min(blend + 1, (len(gap) + 1) / 2)
            if len(gap) <= 2 * reach:
                towards = _smoothstep((gap - gap[0] + 1) / (len(gap) + 1))
                weight[gap] = towards if gap[-1] < start else 1.0 - towards
        lower = np.maximum(lower, np.clip(1.0 - distance / ramp, 0.0, 1.0))
        anchors.append((k, weight))
    return lower, anchors


def _merge_short_lifts(runs: list[tuple[int, int]], min_gap: int) -> list[tuple[int, int]]:
    """The contact runs with every gap shorter than `min_gap` frames closed (a lift that short is no step)."""
    merged: list[tuple[int, int]] = []
    for start, stop in runs:
        if merged and start - merged[-1][1] < min_gap:
            merged[-1] = (merged[-1][0], stop)
        else:
            merged.append((start, stop))
    return merged


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in a 1-D mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _hinge_blocks(tree: KinematicTree, key_points: tuple[_KeyPoint, ...]) -> list[np.ndarray]:
    """The hinges (as indices into the IK's degrees of freedom, root first) in groups that no key
    point couples: the connected sets of hinges that move a common key point, and each hinge that
    moves none on its own."""
    group = list(range(tree.n_hinges))

    def find(h: int) -> int:
        while group[h] != h:
            h = group[h]
        return h

    for kp in key_points:
        hinges = np.flatnonzero(tree.moves[kp.robot_body])
        for h in hinges[1:]:
            group[find(int(h))] = find(int(hinges[0]))
    roots = sorted({find(h) for h in range(tree.n_hinges)})
    return [ROOT_DOF + np.array([h for h in range(tree.n_hinges) if find(h) == r]) for r in roots]
