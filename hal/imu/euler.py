"""Roll, pitch, yaw (Z-Y-X: yaw about z, then pitch about the new y, then roll about the newest x;
R = Rz(yaw) Ry(pitch) Rx(roll)) to and from unit quaternions (w, x, y, z), in radians."""

from __future__ import annotations

import numpy as np

from insactor.sim.rotations import quat_mul


def quat_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """The quaternion of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = roll_rad / 2.0, pitch_rad / 2.0, yaw_rad / 2.0
    qx = np.array([np.cos(r), np.sin(r), 0.0, 0.0])
    qy = np.array([np.cos(p), 0.0, np.sin(p), 0.0])
    qz = np.array([np.cos(y), 0.0, 0.0, np.sin(y)])
    return quat_mul(qz, quat_mul(qy, qx))


def rpy_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """(roll in (-pi, pi], pitch in [-pi/2, pi/2], yaw in (-pi, pi]) of a unit quaternion."""
    w, x, y, z = (float(v) for v in q)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return float(roll), float(pitch), float(yaw)
