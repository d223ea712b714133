"""The simulated humanoid behind the bus emulators (software in the loop).

The emulated servos read present positions and velocities from it and put their goals and PD
commands into it; whoever owns time steps it: a test calls `step()`, the `emulate` command runs
`run_realtime()`. Every access holds one lock, so emulator threads and the stepping thread agree.
`after_step` callables run after each `step()` (outside the lock): a streaming device such as the
emulated IMU publishes the new state there. `hold_root()` hangs the robot in a gantry (the root's
pose held, its velocity zero, the joints free), as a humanoid is commissioned before its controller
takes its weight; `release_root()` lets it go.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import mujoco
import numpy as np

from insactor.hal.interface import ImuReading
from insactor.hal.mujoco_io import MujocoJoints
from insactor.robot import RobotConfig
from insactor.sim.model import build_model


class MujocoPlant:
    """A MuJoCo humanoid that emulated servos drive joint by joint (all joints start limp)."""

    def __init__(self, robot: RobotConfig, model: mujoco.MjModel | None = None, data: mujoco.MjData | None = None):
        model = model if model is not None else build_model(robot)
        data = data if data is not None else mujoco.MjData(model)
        self.joints = MujocoJoints(robot, model, data)
        self.lock = threading.Lock()
        self.powered = threading.Event()
        self.after_step: list[Callable[[], None]] = []
        self._held_root: np.ndarray | None = None
        self._root_qpos, self._root_qvel = self.joints.index.layout.root_qpos, self.joints.index.layout.root_qvel
        self.joints.set_gains(0.0, 0.0)
        mujoco.mj_forward(model, data)

    def time_s(self) -> float:
        """The simulation's clock (s)."""
        return float(self.joints.data.time)

    def state(self, joint: int) -> tuple[float, float]:
        """(position rad, velocity rad/s) of one joint in the model's joint frame."""
        with self.lock:
            return (float(self.joints.data.qpos[self.joints.index.qpos_adr[joint]]),
                    float(self.joints.data.qvel[self.joints.index.qvel_adr[joint]]))

    def torque_nm(self, joint: int) -> float:
        """Torque the joint's actuator (plus feed-forward) applies now."""
        with self.lock:
            return float(self.joints.joint_torques_nm()[joint])

    def command(self, joint: int, target_rad: float, kp: float, kd: float, bias_nm: float = 0.0) -> None:
        """PD command of one joint: kp (target - q) - kd qdot + bias; kp = kd = 0 is limp."""
        if kp > 0.0:
            self.powered.set()
        with self.lock:
            self.joints.set_targets(np.array([target_rad]), np.array([joint]))
            self.joints.set_gains(np.array([kp]), np.array([kd]), np.array([joint]))
            self.joints.set_bias(np.array([bias_nm]), np.array([joint]))

    def read_imu(self) -> ImuReading:
        """The emulated IMU: the model's IMU sensors."""
        with self.lock:
            return self.joints.read_imu()

    def step(self, substeps: int = 1) -> None:
        """Advance the physics by `substeps` of mj_step."""
        with self.lock:
            data = self.joints.data
            for _ in range(substeps):
                mujoco.mj_step(self.joints.model, data)
                if self._held_root is not None:
                    data.qpos[self._root_qpos] = self._held_root
                    data.qvel[self._root_qvel] = 0.0
            if self._held_root is not None:
                mujoco.mj_forward(self.joints.model, data)
        for listener in self.after_step:
            listener()

    def hold_root(self) -> None:
        """Hold the root where it is now (a gantry) until `release_root()`."""
        with self.lock:
            self._held_root = self.joints.data.qpos[self._root_qpos].copy()

    def release_root(self) -> None:
        """Let the root go (the robot stands on its own from the next step)."""
        with self.lock:
            self._held_root = None

    def run_realtime(self, stop: threading.Event) -> None:
        """Step in wall-clock time (one control tick of substeps per tick) until `stop` is set.

        Time starts at the first stiff command: until then the robot is held, as on a stand,
        instead of collapsing limp before anyone has connected."""
        while not self.powered.wait(0.05):
            if stop.is_set():
                return
        robot = self.joints.robot
        tick_s = robot.control_dt_s
        deadline_s = time.monotonic()
        while not stop.is_set():
            self.step(robot.physics_substeps)
            deadline_s += tick_s
            delay_s = deadline_s - time.monotonic()
            if delay_s > 0:
                stop.wait(delay_s)
            else:
                deadline_s = time.monotonic()
