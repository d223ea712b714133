"""Roll, pitch, yaw (Z-Y-X: yaw about z, then pitch about the new y, then roll about the newest x;
R = Rz(yaw) Ry(pitch) Rx(roll)) to and from unit quaternions (w, x, y, z), in radians."""

from __future__ import annotations

import math

import numpy as np


def quat_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """The quaternion of R = Rz(yaw) Ry(pitch) Rx(roll) (the product qz qy qx written out: scalar
    arithmetic, a tenth of the time of three numpy quaternions in a control cycle)."""
    cr, sr = math.cos(roll_rad / 2.0), math.sin(roll_rad / 2.0)
    cp, sp = math.cos(pitch_rad / 2.0), math.sin(pitch_rad / 2.0)
    cy, sy = math.cos(yaw_rad / 2.0), math.sin(yaw_rad / 2.0)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def rpy_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """(roll in (-pi, pi], pitch in [-pi/2, pi/2], yaw in (-pi, pi]) of a unit quaternion."""
    w, x, y, z = (float(v) for v in q)
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return float(roll), float(pitch), float(yaw)
