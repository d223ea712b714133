"""The simulated robot behind the bus emulators (software in the loop).

The emulated servos read present positions and velocities from it and put their goals and PD
commands into it; whoever owns time steps it: a test or the node calls `step()`, the `emulate`
command runs `run_realtime()`. Every access holds one lock, so emulator threads and the stepping
thread agree. `after_step` callables run after each `step()` (outside the lock): a streaming device
such as the emulated IMU publishes the new state there. `before_substep` callables run before each
physics substep (inside the lock): servo physics (`servo_physics.py`) puts its joint torques there. `hold_root()` hangs the robot in a gantry,
as a humanoid is commissioned before its controller takes its weight; `release_root()` lets it go.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

import mujoco
import numpy as np

from insactor.hal.interface import ImuReading
from insactor.hal.mujoco_io import MujocoImu
from insactor.sim.world import World


class MujocoPlant:
    """A MuJoCo world that emulated servos drive joint by joint (all joints start limp)."""

    def __init__(self, world: World):
        self.world = world
        self.joints = world.joints
        self.imu = MujocoImu(world)
        self.lock = threading.Lock()
        self.powered = threading.Event()
        self.after_step: list[Callable[[], None]] = []
        self.before_substep: list[Callable[[], None]] = []
        self.joints.set_gains(0.0, 0.0)
        mujoco.mj_forward(world.model, world.data)

    def time_s(self) -> float:
        """The simulation's clock (s)."""
        return float(self.world.data.time)

    def state(self, joint: int) -> tuple[float, float]:
        """(position rad, velocity rad/s) of one joint in the model's joint frame."""
        with self.lock:
            return (float(self.world.data.qpos[self.world.index.qpos_adr[joint]]),
                    float(self.world.data.qvel[self.world.index.qvel_adr[joint]]))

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
        """The emulated IMU: the world's IMU sensors."""
        with self.lock:
            return self.imu.read_imu()

    def step(self, substeps: int = 1) -> None:
        """Advance the world by `substeps` of mj_step (the box thrown first when it is due), running
        the `before_substep` callables before each."""
        with self.lock:
            self.world.advance(substeps, self._before_substep if self.before_substep else None)
        for listener in self.after_step:
            listener()

    def _before_substep(self) -> None:
        for drive in self.before_substep:
            drive()

    def hold_root(self) -> None:
        """Hold the root where it is now (a gantry) until `release_root()`."""
        with self.lock:
            self.world.hold_root()

    def release_root(self) -> None:
        """Let the root go (the robot stands on its own from the next step)."""
        with self.lock:
            self.world.release_root()

    def run_realtime(self, stop: threading.Event) -> None:
        """Step in wall-clock time (one control tick of substeps per tick) until `stop` is set.

        Time starts at the first stiff command: until then the robot is held, as on a stand,
        instead of collapsing limp before anyone has connected."""
        while not self.powered.wait(0.05):
            if stop.is_set():
                return
        robot = self.world.robot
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
