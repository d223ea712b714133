"""Operations on state sequences (T, dim) in the sim/state.py layout, used by the corpus and the sampler.

Body quantities in that layout are already in the heading frame, so moving or turning a whole
sequence on the floor only changes the world root position and orientation. Every function here
takes and returns plain float arrays and leaves its input untouched.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from insactor.planners.kinematics import CONTACT_HEIGHT_M, foot_corners
from insactor.sim.rotations import heading_angle, quat_mul, quat_normalize, quat_slerp, rotate, yaw_quat
from insactor.sim.state import StateLayout

_MIRROR_VEC = np.array([1.0, -1.0, 1.0])
_MIRROR_PSEUDO = np.array([-1.0, 1.0, -1.0])
_MIRROR_QUAT = np.array([1.0, -1.0, 1.0, -1.0])


@lru_cache(maxsize=1)
def humanoid_layout() -> StateLayout:
    """The state layout of the built-in humanoid."""
    from insactor.robot import load_robot
    from insactor.sim.model import robot_layout

    return robot_layout(load_robot()).state


def move_on_floor(states: np.ndarray, layout: StateLayout, yaw_rad: float, shift_xy: np.ndarray) -> np.ndarray:
    """The sequence turned by `yaw_rad` about the world origin's z axis, then shifted by `shift_xy` (m)."""
    out = np.array(states, dtype=float, copy=True)
    turn = yaw_quat(np.full(out.shape[:-1], float(yaw_rad)))
    root = out[..., layout.root_pos]
    root[..., :] = rotate(turn, root)
    root[..., :2] += np.asarray(shift_xy, dtype=float)
    out[..., layout.root_quat] = quat_normalize(quat_mul(turn, out[..., layout.root_quat]))
    return out


def root_frame(state: np.ndarray, layout: StateLayout) -> tuple[float, np.ndarray]:
    """Heading (rad) and floor position (m) of one state's root."""
    return float(heading_angle(state[layout.root_quat])), np.array(state[layout.root_pos][:2], dtype=float)


def canonicalise(states: np.ndarray, layout: StateLayout) -> np.ndarray:
    """The sequence moved so that its first frame's root is at the floor origin with heading 0."""
    yaw, xy = root_frame(states[0], layout)
    c, s = np.cos(-yaw), np.sin(-yaw)
    shift = -np.array([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]])
    return move_on_floor(states, layout, -yaw, shift)


def continuous_quats(states: np.ndarray, layout: StateLayout) -> np.ndarray:
    """Quaternion signs chosen so each quaternion has w >= 0 in frame 0 and never flips between frames."""
    out = np.array(states, dtype=float, copy=True)
    for sl, n in ((layout.root_quat, 1), (layout.body_quat, layout.n_bodies)):
        q = out[:, sl].reshape(len(out), n, 4)
        step = np.ones((len(q), n))
        step[0] = np.where(q[0, :, 0] < 0, -1.0, 1.0)
        step[1:] = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0)
        out[:, sl] = (q * np.cumprod(step, axis=0)[:, :, None]).reshape(len(out), 4 * n)
    return out


def mirror_permutation(layout: StateLayout) -> np.ndarray:
    """For each body, the index of its left/right counterpart (itself when it has none)."""
    names = list(layout.body_names)

    def other(name: str) -> str:
        if name.startswith("left_"):
            return "right_" + name[5:]
        if name.startswith("right_"):
            return "left_" + name[6:]
        return name

    return np.array([names.index(other(n)) for n in names])


def mirror(states: np.ndarray, layout: StateLayout) -> np.ndarray:
    """The left/right mirror image of a sequence (reflection y -> -y, left and right bodies swapped).

    Exact for a character whose left and right halves mirror each other (the humanoid's do).
    """
    p = layout.split(np.asarray(states, dtype=float))
    perm = mirror_permutation(layout)
    return layout.join(
        p["root_pos"] * _MIRROR_VEC,
        p["root_quat"] * _MIRROR_QUAT,
        (p["body_pos"] * _MIRROR_VEC)[..., perm, :],
        (p["body_quat"] * _MIRROR_QUAT)[..., perm, :],
        (p["body_linvel"] * _MIRROR_VEC)[..., perm, :],
        (p["body_angvel"] * _MIRROR_PSEUDO)[..., perm, :],
    )


def append_aligned(first: np.ndarray, second: np.ndarray, layout: StateLayout, blend_frames: int) -> np.ndarray:
    """`second` moved to continue from `first`'s last frame, cross-faded over `blend_frames` frames.

    The second sequence's first frame is put on the floor where `first` ends (same root position
    and heading), then moved so that the feet down in both `first`'s last frame and the frame that
    follows it (`second`'s second) stay where they stand (`standing_foot_shift`, the mean over such
    feet): a cycle whose last frame does not quite close on its first would otherwise slide the
    standing foot at the seam. The
    last `blend_frames` frames of `first` and first ones of `second` are blended (positions and
    velocities linearly, orientations by slerp), so the result is len(first) + len(second) -
    blend_frames - 1 frames long.
    """
    yaw_a, xy_a = root_frame(first[-1], layout)
    moved = move_on_floor(canonicalise(second, layout), layout, yaw_a, xy_a)
    moved[:, layout.root_pos.start + 2] = second[:, layout.root_pos.start + 2]
    follower = moved[min(1, len(moved) - 1)]
    moved[:, layout.root_pos.start : layout.root_pos.start + 2] += standing_foot_shift(first[-1], follower, layout)
    k = max(int(blend_frames), 0)
    head, tail = first[: len(first) - k], moved[1:]
    if k == 0:
        return np.concatenate([head, tail])
    a, b = first[len(first) - k :], tail[:k]
    w = (np.arange(1, k + 1) / (k + 1))[:, None]
    blended = (1 - w) * a + w * b
    for sl, n in ((layout.root_quat, 1), (layout.body_quat, layout.n_bodies)):
        qa = a[:, sl].reshape(k, n, 4)
        qb = b[:, sl].reshape(k, n, 4)
        blended[:, sl] = quat_slerp(qa, qb, np.broadcast_to(w, (k, n))).reshape(k, 4 * n)
    return np.concatenate([head, blended, tail[k:]])


def standing_foot_shift(state_a: np.ndarray, state_b: np.ndarray, layout: StateLayout) -> np.ndarray:
    """The floor shift (m) that puts each foot down in both states (its lowest corner in `state_a`
    below the contact height there and in `state_b`) where it stands in `state_a`, averaged over
    such feet; zero where no foot is down in both."""
    corners = foot_corners(np.stack([state_a, state_b]), layout)
    lowest = np.argmin(corners[0, :, :, 2], axis=-1)
    feet = np.arange(corners.shape[1])
    a, b = corners[0, feet, lowest], corners[1, feet, lowest]
    down = (a[:, 2] < CONTACT_HEIGHT_M) & (b[:, 2] < CONTACT_HEIGHT_M)
    if not down.any():
        return np.zeros(2)
    return (a[down, :2] - b[down, :2]).mean(axis=0)


def smooth_upper_envelope(values: np.ndarray, half_width: int) -> np.ndarray:
    """The `half_width`-frame box average of the values' running maximum over +-`half_width` frames:
    at least every value, with no step between neighbours where a single value spikes."""
    if half_width <= 0:
        return np.array(values, dtype=float, copy=True)
    w = half_width
    padded = np.pad(np.asarray(values, dtype=float), w, constant_values=-np.inf)
    running_max = np.lib.stride_tricks.sliding_window_view(padded, 2 * w + 1).max(axis=1)
    return np.convolve(np.pad(running_max, w, mode="edge"), np.full(2 * w + 1, 1.0 / (2 * w + 1)), mode="valid")


def lift_onto_floor(states: np.ndarray, layout: StateLayout, start: int = 0, smooth_half_width: int = 0) -> np.ndarray:
    """The sequence with each frame from `start` on whose lowest foot corner is below the floor
    raised (root and every body) by that depth, so no foot goes through the floor; other frames
    unchanged. With `smooth_half_width` w > 0 the lift is the depth's `smooth_upper_envelope`: no
    less in any frame, and eased in and out over about 2w frames instead of stepping."""
    out = np.array(states, dtype=float, copy=True)
    depth = np.maximum(-foot_corners(out, layout)[..., 2].min(axis=(1, 2)), 0.0)
    depth[:start] = 0.0
    depth = smooth_upper_envelope(depth, smooth_half_width)
    depth[:start] = 0.0
    out[:, layout.root_pos.start + 2] += depth
    out[:, layout.body_pos.start + 2 : layout.body_pos.stop : 3] += depth[:, None]
    return out


def loop_to_length(states: np.ndarray, layout: StateLayout, n_frames: int) -> np.ndarray:
    """A looping clip repeated cycle after cycle (each cycle starting where the last ended) to `n_frames`."""
    out = np.array(states, dtype=float, copy=True)
    while len(out) < n_frames:
        out = append_aligned(out, states, layout, blend_frames=0)
    return out[:n_frames]


def hold_to_length(states: np.ndarray, layout: StateLayout, n_frames: int) -> np.ndarray:
    """A clip padded to `n_frames` by holding its last pose still (velocities zero)."""
    out = np.array(states[:n_frames], dtype=float, copy=True)
    if len(out) >= n_frames:
        return out
    last = out[-1].copy()
    last[layout.body_linvel] = 0.0
    last[layout.body_angvel] = 0.0
    return np.concatenate([out, np.repeat(last[None], n_frames - len(out), axis=0)])


def change_speed(states: np.ndarray, layout: StateLayout, factor: float) -> np.ndarray:
    """The sequence played `factor` times as fast (same frame rate): resampled, velocities scaled."""
    times = np.arange(0.0, len(states) - 1 + 1e-9, factor)
    return resample(states, layout, times, np.full(len(times), float(factor)))


def resample(states: np.ndarray, layout: StateLayout, times: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """The sequence read at fractional frame `times` (increasing, within the sequence), playing at
    `rates` source frames per output frame there: positions interpolated, orientations slerped,
    velocities scaled by the rate."""
    states = continuous_quats(np.asarray(states, dtype=float), layout)
    t = np.asarray(times, dtype=float)
    i = np.minimum(np.floor(t).astype(int), len(states) - 2)
    w = (t - i)[:, None]
    out = (1 - w) * states[i] + w * states[i + 1]
    for sl, n in ((layout.root_quat, 1), (layout.body_quat, layout.n_bodies)):
        qa = states[i][:, sl].reshape(len(t), n, 4)
        qb = states[i + 1][:, sl].reshape(len(t), n, 4)
        out[:, sl] = quat_slerp(qa, qb, np.broadcast_to(w, (len(t), n))).reshape(len(t), 4 * n)
    rate = np.asarray(rates, dtype=float)[:, None]
    out[:, layout.body_linvel] *= rate
    out[:, layout.body_angvel] *= rate
    return out


def normalise_quats(states: np.ndarray, layout: StateLayout) -> np.ndarray:
    """The sequence with every quaternion scaled to unit length (for network outputs)."""
    out = np.array(states, dtype=float, copy=True)
    for sl, n in ((layout.root_quat, 1), (layout.body_quat, layout.n_bodies)):
        q = out[..., sl].reshape(out.shape[:-1] + (n, 4))
        out[..., sl] = quat_normalize(q).reshape(out.shape[:-1] + (4 * n,))
    return out
