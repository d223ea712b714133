"""The simulation backend: the HAL interface on an MjModel/MjData that it is handed.

The backend never steps the physics by itself: the sim runner owns time and calls mj_step (or
`step()`, which runs `robot.physics_substeps` substeps, one control tick) between read and write.
Targets go to data.ctrl of the position actuators; state comes from qpos/qvel; the IMU from the
imu_quat/imu_gyro/imu_accel sensors. Damping and torque off rewrite the actuators' gains in the
model (kp 0 / kp and kv 0); arm restores the config's gains.
"""

from __future__ import annotations

import mujoco
import numpy as np

from insactor.hal.interface import Hal, ImuReading, JointState
from insactor.hal.mujoco_io import MujocoJoints
from insactor.robot import RobotConfig


class MujocoHal(Hal):
    """HAL backend on a MuJoCo model and data owned by the caller."""

    def __init__(self, robot: RobotConfig, model: mujoco.MjModel, data: mujoco.MjData):
        self.joints = MujocoJoints(robot, model, data)
        super().__init__(robot, imu=self.joints)

    def step(self, substeps: int | None = None) -> None:
        """Advance the physics by `substeps` (default: one control tick) of mj_step."""
        n = self.robot.physics_substeps if substeps is None else substeps
        for _ in range(n):
            mujoco.mj_step(self.joints.model, self.joints.data)

    def read_imu(self) -> ImuReading:
        """The simulated IMU (sensor data as of the last mj_step or mj_forward)."""
        return self.joints.read_imu()

    def _connect(self) -> None:
        self.joints.set_gains(0.0, 0.0)

    def _arm(self, hold_rad: np.ndarray) -> None:
        self.joints.set_targets(hold_rad)
        self.joints.restore_gains()

    def _read(self) -> JointState:
        return JointState(self.joints.positions_rad(), self.joints.velocities_rad_s(), self.now_s())

    def _write(self, targets_rad: np.ndarray) -> None:
        self.joints.set_targets(targets_rad)

    def _damp(self) -> None:
        self.joints.set_gains(0.0, self.joints.kd)

    def _torque_off(self) -> None:
        self.joints.set_gains(0.0, 0.0)

    def _close(self) -> None:
        """Nothing to release: the model and data belong to the caller."""
