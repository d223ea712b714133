"""The robot's joints and position actuators inside an MjModel/MjData, in config joint order.

A MuJoCo position actuator computes force = kp * (ctrl - q) - kv * qdot; `set_targets` writes ctrl
(clipped to each joint's range), `set_gains` rewrites kp and kv per actuator (kp 0 = damping, both
0 = limp), `set_bias` adds a feed-forward joint torque. The world (sim/world.py) steps the physics.
"""

from __future__ import annotations

import mujoco
import numpy as np

from insactor.robot import RobotConfig
from insactor.sim.model import ModelIndex, model_index


class MujocoJoints:
    """The robot's hinges and their actuators in one MjModel/MjData pair."""

    def __init__(self, robot: RobotConfig, model: mujoco.MjModel, data: mujoco.MjData, index: ModelIndex | None = None):
        self.robot = robot
        self.model = model
        self.data = data
        self.index = index if index is not None else model_index(model, robot)
        self.kp = np.array([j.kp for j in robot.joints])
        self.kd = np.array([j.kd for j in robot.joints])
        self.lower_rad = np.array([j.range_rad[0] for j in robot.joints])
        self.upper_rad = np.array([j.range_rad[1] for j in robot.joints])

    def positions_rad(self) -> np.ndarray:
        """Hinge angles in config order."""
        return self.data.qpos[self.index.qpos_adr].copy()

    def velocities_rad_s(self) -> np.ndarray:
        """Hinge angular velocities in config order."""
        return self.data.qvel[self.index.qvel_adr].copy()

    def joint_torques_nm(self) -> np.ndarray:
        """Actuator torque on each hinge in config order (plus any applied bias torque)."""
        return self.data.actuator_force[self.index.actuator_ids] + self.data.qfrc_applied[self.index.qvel_adr]

    def set_targets(self, targets_rad: np.ndarray, joints: np.ndarray | slice = slice(None)) -> None:
        """Position targets (rad) of the given joints (default all) into data.ctrl, clipped to
        the joints' ranges: nothing outside a range reaches an actuator."""
        self.data.ctrl[self.index.actuator_ids[joints]] = np.clip(targets_rad, self.lower_rad[joints], self.upper_rad[joints])

    def set_gains(self, kp: np.ndarray | float, kd: np.ndarray | float, joints: np.ndarray | slice = slice(None)) -> None:
        """Stiffness (N m/rad) and damping (N m s/rad) of the given joints' position actuators."""
        act = self.index.actuator_ids[joints]
        self.model.actuator_gainprm[act, 0] = kp
        self.model.actuator_biasprm[act, 1] = -np.asarray(kp)
        self.model.actuator_biasprm[act, 2] = -np.asarray(kd)

    def set_bias(self, torque_nm: np.ndarray | float, joints: np.ndarray | slice = slice(None)) -> None:
        """Feed-forward torque (N m) on the given hinges, held until changed."""
        self.data.qfrc_applied[self.index.qvel_adr[joints]] = torque_nm

    def restore_gains(self) -> None:
        """The config's kp and kd on every actuator."""
        self.set_gains(self.kp, self.kd)
