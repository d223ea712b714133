"""Quaternion and rotation helpers on numpy arrays (quaternions are w, x, y, z; batched on leading axes)."""

from __future__ import annotations

from typing import Callable

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternion with non-negative w (one of the two equal rotations)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_to_mat(q: np.ndarray, stack: Callable = np.stack) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4), w x y z. `stack` joins arrays
    along an axis (`torch.stack` makes the same matrices of torch tensors)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return stack(
        [
            stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def mat_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (w >= 0) of rotation matrices (..., 3, 3), vectorised over the leading axes.

    Each matrix takes the largest of the four candidates (4w^2, 4x^2, 4y^2, 4z^2 from the trace and
    the diagonal) as the component it divides by, so no division comes near zero."""
    m = np.asarray(m, dtype=float)
    r = m.reshape(-1, 3, 3)
    d0, d1, d2 = r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]
    big = np.stack([d0 + d1 + d2, d0 - d1 - d2, d1 - d0 - d2, d2 - d0 - d1], axis=-1)
    k = np.argmax(big, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(1.0 + np.take_along_axis(big, k[:, None], axis=-1)[:, 0], 1e-300))
    zy, yz = r[:, 2, 1], r[:, 1, 2]
    xz, zx = r[:, 0, 2], r[:, 2, 0]
    yx, xy = r[:, 1, 0], r[:, 0, 1]
    candidates = np.stack(
        [
            np.stack([0.25 * s, (zy - yz) / s, (xz - zx) / s, (yx - xy) / s], axis=-1),
            np.stack([(zy - yz) / s, 0.25 * s, (xy + yx) / s, (xz + zx) / s], axis=-1),
            np.stack([(xz - zx) / s, (xy + yx) / s, 0.25 * s, (yz + zy) / s], axis=-1),
            np.stack([(yx - xy) / s, (xz + zx) / s, (yz + zy) / s, 0.25 * s], axis=-1),
        ],
        axis=1,
    )
    out = np.take_along_axis(candidates, k[:, None, None], axis=1)[:, 0]
    return quat_normalize(out).reshape(m.shape[:-2] + (4,))


def axis_angle_to_quat(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions of rotations by `angle` (rad) about unit `axis`."""
    half = np.asarray(angle)[..., None] / 2.0
    return np.concatenate([np.cos(half), np.sin(half) * np.asarray(axis)], axis=-1)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis * angle, angle in [0, pi]) of unit quaternions."""
    q = quat_normalize(q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-12), 2.0)
    return v * scale


def quat_slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation from a (t=0) to b (t=1) along the shorter arc."""
    t = np.asarray(t, dtype=float)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    near = sin < 1e-6
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / np.where(near, 1.0, sin))
    wb = np.where(near, t, np.sin(t * theta) / np.where(near, 1.0, sin))
    return quat_normalize(wa * a + wb * b)


def heading_angle(q: np.ndarray) -> np.ndarray:
    """Yaw (rad) of the body x axis projected on the floor, for z-up world quaternions."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """Quaternions of rotations by `yaw` (rad) about the world z axis."""
    yaw = np.asarray(yaw, dtype=float)
    zeros = np.zeros_like(yaw)
    return np.stack([np.cos(yaw / 2), zeros, zeros, np.sin(yaw / 2)], axis=-1)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors v rotated by unit quaternions q."""
    return np.einsum("...ij,...j->...i", quat_to_mat(q), v)


def hinge_angles(rel: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Angles of 1 or 3 hinges (rows of `axes`, orthonormal) whose chain gives rotation matrix `rel`.

    The chain is intrinsic: rel = R(a1, q1) @ R(a2, q2) @ R(a3, q3). A single hinge takes the
    twist of `rel` about its axis. Batched over the leading axes of `rel`.
    """
    axes = np.asarray(axes, dtype=float)
    if axes.shape == (1, 3):
        q = mat_to_quat(rel)
        return (2.0 * np.arctan2(q[..., 1:] @ axes[0], q[..., 0]))[..., None]
    basis = axes.T.copy()
    sign3 = 1.0
    if np.linalg.det(basis) < 0:
        basis[:, 2] *= -1.0
        sign3 = -1.0
    m = np.einsum("ji,...jk,kl->...il", basis, rel, basis)
    b = np.arcsin(np.clip(m[..., 0, 2], -1.0, 1.0))
    a = np.arctan2(-m[..., 1, 2], m[..., 2, 2])
    c = np.arctan2(-m[..., 0, 1], m[..., 0, 0])
    return np.stack([a, b, sign3 * c], axis=-1)


def hinge_chain_matrix(angles: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Rotation matrix of an intrinsic hinge chain (the inverse of `hinge_angles`)."""
    angles = np.asarray(angles, dtype=float)
    q = axis_angle_to_quat(axes[0], angles[..., 0])
    for k in range(1, len(axes)):
        q = quat_mul(q, axis_angle_to_quat(axes[k], angles[..., k]))
    return quat_to_mat(q)


def hinge_angles_continuous(rels: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Hinge angles along a sequence of rotation matrices (T, 3, 3), continuous in time.

    Of the two equivalent solutions of a three-hinge chain, (a, b, c) and (a + pi, pi - b, c + pi),
    and of their 2 pi shifts, each frame takes the one nearest the previous frame's angles, so
    passing close to the chain's singularity does not flip the first and third hinge.
    """
    angles = hinge_angles(rels, axes)
    if angles.shape[-1] == 1:
        return np.unwrap(angles, axis=0)
    out = np.empty_like(angles)
    prev = angles[0]
    for t, (a, b, c) in enumerate(angles):
        candidates = np.array([[a, b, c], [a + np.pi, np.pi - b, c + np.pi]])
        candidates = prev + (candidates - prev + np.pi) % (2 * np.pi) - np.pi
        best = candidates[np.argmin(np.abs(candidates - prev).sum(axis=1))]
        out[t] = best
        prev = best
    return out
