"""Kinematic plausibility of state sequences: root speed, heading steps, foot skating, floor penetration.

Computed from the states alone (no simulation), the same way for plans and for the real clips,
so the two can be compared. Feet are boxes in their bodies' frames (`FootBoxes`): by default the
humanoid's (MJCF: centre (0.045, 0, -0.0225) in the foot frame, half-sizes (0.0885, 0.045,
0.0275)); another robot's come from its model (`model_foot_boxes`). A foot is in contact while
its lowest corner is below its `FootBoxes.contact_height_m` (CONTACT_HEIGHT_M for the humanoid).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from itertools import product

import mujoco
import numpy as np

from insactor.sim.rotations import heading_angle, quat_normalize, quat_to_mat
from insactor.sim.state import StateLayout

FOOT_BODIES = ("right_foot", "left_foot")
FOOT_BOX_CENTRE_M = np.array([0.045, 0.0, -0.0225])
FOOT_BOX_HALF_M = np.array([0.0885, 0.045, 0.0275])
CONTACT_HEIGHT_M = 0.02


@dataclass(frozen=True)
class KinematicStats:
    """Per-sequence figures: root speed p99 (m/s), heading change between frames p99 (deg), mean foot
    speed in contact (m/s), the share of frame pairs in which a foot is in contact (mean over the
    feet: a plan whose feet hover above the floor has none, and no skating to measure), mean and
    max penetration (m)."""

    root_speed_p99_m_s: float
    heading_step_p99_deg: float
    foot_skate_m_s: float
    contact_fraction: float
    penetration_mean_m: float
    penetration_max_m: float

    def as_dict(self) -> dict[str, float]:
        """Rounded for JSON."""
        return {k: round(v, 4) for k, v in asdict(self).items()}


_BOX_SIGNS = np.array(list(product((-1, 1), repeat=3)), dtype=float)


def box_corners_m(centre_m: np.ndarray, half_m: np.ndarray) -> np.ndarray:
    """(8, 3) corners of a box, in the order `foot_corners` gives them."""
    return np.asarray(centre_m, dtype=float) + np.asarray(half_m, dtype=float) * _BOX_SIGNS


def foot_box_corners_m() -> np.ndarray:
    """(8, 3) corners of the humanoid's foot box in the foot frame, in the order `foot_corners` gives them."""
    return box_corners_m(FOOT_BOX_CENTRE_M, FOOT_BOX_HALF_M)


@dataclass(frozen=True)
class FootBoxes:
    """The feet of a character: their body names, the 8 corners (F, 8, 3) of each foot's box in its
    body's frame, in metres, and the height below which a foot's lowest corner is in contact."""

    bodies: tuple[str, ...]
    corners_m: np.ndarray
    contact_height_m: float = CONTACT_HEIGHT_M


HUMANOID_FEET = FootBoxes(FOOT_BODIES, np.stack([foot_box_corners_m()] * len(FOOT_BODIES)))
"""The humanoid's feet, the default of every function here."""


def model_foot_boxes(model: mujoco.MjModel, bodies: tuple[str, ...]) -> FootBoxes:
    """The feet `bodies` of a compiled model: for each, the box in its frame around the bounding
    boxes of its colliding geoms (MuJoCo's `geom_aabb`)."""
    colliding = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    corners = []
    for name in bodies:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        geoms = np.flatnonzero((model.geom_bodyid == body) & colliding)
        if len(geoms) == 0:
            raise ValueError(f"foot body {name!r} has no colliding geom")
        points = []
        for g in geoms:
            rot = quat_to_mat(model.geom_quat[g])
            points.append(model.geom_pos[g] + box_corners_m(model.geom_aabb[g, :3], model.geom_aabb[g, 3:]) @ rot.T)
        points = np.concatenate(points)
        low, high = points.min(axis=0), points.max(axis=0)
        corners.append(box_corners_m((low + high) / 2, (high - low) / 2))
    return FootBoxes(tuple(bodies), np.stack(corners))


def foot_corners(states: np.ndarray, layout: StateLayout, feet: FootBoxes = HUMANOID_FEET) -> np.ndarray:
    """World positions (T, F, 8, 3) of the 8 corners of each foot box (quaternions taken at unit length)."""
    parts = layout.split(states)
    ids = [layout.body_names.index(n) for n in feet.bodies]
    rot = quat_to_mat(quat_normalize(parts["body_quat"][:, ids]))
    local = parts["body_pos"][:, ids, None, :] + feet.corners_m[None] @ np.swapaxes(rot, -1, -2)
    c, s = (v[:, None, None] for v in heading_cos_sin(parts["root_quat"]))
    root = parts["root_pos"][:, None, None, :]
    world = local.copy()
    world[..., 0] = c * local[..., 0] - s * local[..., 1] + root[..., 0]
    world[..., 1] = s * local[..., 0] + c * local[..., 1] + root[..., 1]
    return world


def lowest_corner_steps(states: np.ndarray, layout: StateLayout,
                        feet: FootBoxes = HUMANOID_FEET) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame pair and foot, the foot's lowest corner at the first frame: its world position there
    and at the next frame (T-1, F, 3 each), and whether it is below the feet's contact height in both (T-1, F)."""
    corners = foot_corners(states, layout, feet)
    low_idx = np.argmin(corners[:-1, ..., 2], axis=-1)[..., None, None]
    now = np.take_along_axis(corners[:-1], low_idx, axis=2)[:, :, 0]
    nxt = np.take_along_axis(corners[1:], low_idx, axis=2)[:, :, 0]
    height = feet.contact_height_m
    return now, nxt, (now[..., 2] < height) & (nxt[..., 2] < height)


def kinematic_stats(states: np.ndarray, layout: StateLayout, fps: float, feet: FootBoxes = HUMANOID_FEET) -> KinematicStats:
    """The figures of one (T, dim) sequence at `fps`, for its `feet`.

    Skating is the horizontal speed of each foot's lowest corner (the point it stands or pivots
    on) over frame pairs where that corner is below the feet's contact height in both frames.
    """
    states = np.asarray(states, dtype=float)
    root_speed = np.linalg.norm(np.diff(states[:, :2], axis=0), axis=-1) * fps
    heading_step = np.abs(np.diff(np.unwrap(heading_angle(states[:, layout.root_quat]))))
    low = foot_corners(states, layout, feet)[..., 2].min(axis=-1)
    now, nxt, contact = lowest_corner_steps(states, layout, feet)
    speed = np.linalg.norm((nxt - now)[..., :2], axis=-1) * fps
    pen = np.maximum(-low, 0.0)
    return KinematicStats(
        root_speed_p99_m_s=float(np.percentile(root_speed, 99)) if len(root_speed) else 0.0,
        heading_step_p99_deg=float(np.degrees(np.percentile(heading_step, 99))) if len(heading_step) else 0.0,
        foot_skate_m_s=float(speed[contact].mean()) if contact.any() else 0.0,
        contact_fraction=float(contact.mean()) if contact.size else 0.0,
        penetration_mean_m=float(pen.mean()),
        penetration_max_m=float(pen.max()),
    )


def heading_cos_sin(root_quats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of the heading (`heading_angle`) of root quaternions (..., 4) that need not be unit
    (a plan's are not before the sampler normalises them); a body x axis pointing straight up or
    down has heading 0."""
    q = root_quats / np.linalg.norm(root_quats, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    along, across = 1 - 2 * (y * y + z * z), 2 * (w * z + x * y)
    length = np.hypot(along, across)
    upright = length > 1e-12
    length = np.where(upright, length, 1.0)
    return np.where(upright, along / length, 1.0), np.where(upright, across / length, 0.0)


def velocity_path_xy(states: np.ndarray, layout: StateLayout, fps: float) -> np.ndarray:
    """Where the root's own velocity takes it: frame 0's root x, y plus the integrated root body's
    (the layout's first body's) velocity (turned from the heading frame into the world), (T, 2). A plan whose root is dragged by
    inpainting while its body walks elsewhere ends away from its root here. The heading is that of
    the normalised root quaternion (a plan's are not unit before the sampler normalises them)."""
    states = np.asarray(states, dtype=float)
    c, s = heading_cos_sin(states[:, layout.root_quat])
    vx, vy = states[:, layout.body_linvel.start], states[:, layout.body_linvel.start + 1]
    world = np.stack([c * vx - s * vy, s * vx + c * vy], axis=-1)
    steps = np.concatenate([np.zeros((1, 2)), np.cumsum(world[:-1], axis=0) / fps])
    return states[0, layout.root_pos.start : layout.root_pos.start + 2] + steps
