"""Reading and commanding the robot's joints inside an MjModel/MjData, in config joint order.

Shared by the MuJoCo backend and the MuJoCo plant that drives the bus emulators. A MuJoCo
position actuator computes force = kp * (ctrl - q) - kv * qdot; `set_gains` rewrites kp and kv
per actuator (kp 0 = damping, both 0 = limp), `set_bias` adds a feed-forward joint torque.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from insactor.hal.interface import ImuReading
from insactor.robot import RobotConfig
from insactor.sim.model import IMU_SITE, model_index


class MujocoJoints:
    """The robot's joints, actuators and IMU sensors in one MjModel/MjData pair."""

    def __init__(self, robot: RobotConfig, model: mujoco.MjModel, data: mujoco.MjData):
        self.robot = robot
        self.model = model
        self.data = data
        self.index = model_index(model, robot)
        self.kp = np.array([j.kp for j in robot.joints])
        self.kd = np.array([j.kd for j in robot.joints])
        self._imu_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, IMU_SITE)

    def positions_rad(self) -> np.ndarray:
        """Hinge angles in config order."""
        return self.data.qpos[self.index.qpos_adr].copy()

    def velocities_rad_s(self) -> np.ndarray:
        """Hinge angular velocities in config order."""
        return self.data.qvel[self.index.qvel_adr].copy()

    def joint_torques_nm(self) -> np.ndarray:
        """Actuator torque on each hinge in config order (plus any applied bias torque)."""
        return self.data.actuator_force[self.index.actuator_ids] + self.data.qfrc_applied[self.index.qvel_adr]

    def read_imu(self) -> ImuReading:
        """The IMU site's sensors as an ImuReading stamped now; an ideal device, so the running
        integral of its acceleration is the site's world velocity (as of the same step as the sensors)."""
        adr = self.index.imu_sensor_adr
        s = self.data.sensordata
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self._imu_site, velocity, 0)
        return ImuReading(
            quat_wxyz=s[adr["imu_quat"]].copy(),
            gyro_rad_s=s[adr["imu_gyro"]].copy(),
            accel_m_s2=s[adr["imu_accel"]].copy(),
            stamp_s=time.monotonic(),
            velocity_integral_m_s=velocity[3:].copy(),
        )

    def set_targets(self, targets_rad: np.ndarray, joints: np.ndarray | slice = slice(None)) -> None:
        """Position targets (rad) of the given joints (default all) into data.ctrl."""
        self.data.ctrl[self.index.actuator_ids[joints]] = targets_rad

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
