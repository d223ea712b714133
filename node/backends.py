"""Where the loop's targets go and where its measurements come from.

`SimBackend`: the MuJoCo world itself (true state; the safe state is damping, kp 0).
`HalBackend`: the safety layer over a HAL (Dynamixel, CAN or MuJoCo) plus the state estimator;
with `--emulate` it also steps the MuJoCo plant behind the emulated buses (write, read, then the
physics, as the dry run does, so a tick is deterministic).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np

from insactor.hal.mujoco_io import MujocoJoints
from insactor.node.features import current_features
from insactor.hal.safety import SafetyLayer, SafetyState
from insactor.robot import RobotConfig
from insactor.node.estimator import StateEstimator
from insactor.sim.layout import RobotLayout
from insactor.sim.rotations import yaw_quat
from insactor.sim.standing import standing_qpos
from insactor.sim.world import FallStatus, World


@dataclass(frozen=True)
class Measured:
    """One measurement: the robot's qpos (nq) and qvel (nv), skill current features, fall test."""

    qpos: np.ndarray
    qvel: np.ndarray
    features: np.ndarray
    fall: FallStatus


class SimBackend:
    """The MuJoCo world as the node's robot."""

    estimated = False
    closed = False

    def __init__(self, world: World):
        self.world = world
        self.layout: RobotLayout = world.layout
        self.joints = MujocoJoints(world.robot, world.model, world.data)
        self._lo = np.array([j.range_rad[0] for j in world.robot.joints])
        self._hi = np.array([j.range_rad[1] for j in world.robot.joints])
        self.passing = True
        self.reason = ""
        self._standing: np.ndarray | None = None

    def stand_at(self, xy: np.ndarray, yaw_rad: float) -> None:
        """Put the character back on its feet: the standing pose at root `xy`, turned by `yaw_rad`,
        at rest (a fall with recovery on)."""
        if self._standing is None:
            self._standing = standing_qpos(self.world.robot)
        qpos = self._standing.copy()
        qpos[:2] = xy
        qpos[3:7] = yaw_quat(np.asarray(yaw_rad, dtype=float))
        self.world.data.qpos[: self.layout.nq] = qpos
        self.world.data.qvel[: self.layout.nv] = 0.0

    def read(self) -> Measured:
        """The true state. Body poses are recomputed first (mj_step leaves them a substep old) by
        `mj_kinematics` alone: the node reads nothing else of the forward pass (no sensors, forces or
        contacts), and the next `mj_step` recomputes all of it from qpos and qvel, so a run steps
        through the same states as with a full `mj_forward` here (tests/node/test_backends.py)."""
        mujoco.mj_kinematics(self.world.model, self.world.data)
        qpos, qvel = self.world.data.qpos[: self.layout.nq].copy(), self.world.data.qvel[: self.layout.nv].copy()
        xpos = self.world.data.xpos[self.world.index.body_ids]
        return Measured(qpos, qvel, current_features(qpos, qvel, xpos), self.world.fall_status())

    def write(self, targets_rad: np.ndarray) -> None:
        """PD targets, clipped to the joint limits, while not in the safe state."""
        if self.passing:
            self.joints.set_targets(np.clip(targets_rad, self._lo, self._hi))

    def advance(self, substeps: int) -> None:
        """Physics time: box throws are checked once per skill tick (substeps = a whole tick or its first part)."""
        if self.world.thrower is not None:
            self.world.thrower.maybe_throw(self.world.data)
        mujoco.mj_step(self.world.model, self.world.data, nstep=substeps)

    def safe(self, reason: str) -> None:
        """The safe state: damping (kp 0, the config's kd)."""
        self.joints.set_gains(0.0, self.joints.kd)
        self.passing = False
        self.reason = reason

    def close(self) -> None:
        """Nothing to release."""


class HalBackend:
    """The safety layer over a HAL, with the state estimator; `plant_step` advances an emulated plant.
    `true_root` (an emulated plant's root qpos (7) and qvel (6)) replaces the estimated root: a
    diagnostic that measures what the estimator costs, the joints still coming from the buses."""

    estimated = True

    def __init__(self, safety: SafetyLayer, estimator: StateEstimator, plant_step: Callable[[int], None] | None = None,
                 true_root: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None):
        self.safety = safety
        self.estimator = estimator
        self.layout: RobotLayout = estimator.index.layout
        self.plant_step = plant_step
        self.true_root = true_root

    @property
    def passing(self) -> bool:
        """Whether targets reach the servos (soft start, running or holding)."""
        return self.safety.state in (SafetyState.SOFT_START, SafetyState.RUNNING, SafetyState.HOLDING)

    @property
    def reason(self) -> str:
        """Why the safety layer damped, faulted or closed."""
        return self.safety.reason

    @property
    def closed(self) -> bool:
        """Whether the safety layer shut down (a stop request: Ctrl-C or SIGTERM)."""
        return self.safety.state is SafetyState.CLOSED

    def read(self) -> Measured:
        """Joints and IMU through the safety layer (stop request, tilt and watchdog applied), estimated."""
        joints, imu = self.safety.read()
        est = self.estimator.update(joints, imu)
        if self.true_root is not None:
            est = self.estimator.override_root(*self.true_root())
        features = current_features(est.qpos, est.qvel, self.estimator.data.xpos[self.estimator.index.body_ids])
        return Measured(est.qpos, est.qvel, features, self.estimator.fall_status())

    def write(self, targets_rad: np.ndarray) -> None:
        """Targets through the safety layer (which passes nothing unless armed)."""
        self.safety.write(targets_rad)

    def advance(self, substeps: int) -> None:
        """Physics of the emulated plant (hardware: time passes by itself). A raw HAL read first is
        the barrier that makes a tick deterministic: its replies come after the emulated servos
        applied the write."""
        if self.plant_step is not None:
            if self.passing:
                self.safety.sync()
            self.plant_step(substeps)

    def safe(self, reason: str) -> None:
        """Damp through the safety layer."""
        self.safety.damp(reason)

    def close(self) -> None:
        """Damp, torque off and close the buses; the reason is the stop request when there was one."""
        if self.safety.state is not SafetyState.CLOSED:
            stop = self.safety.stop
            self.safety.shutdown(f"stop requested by {stop.received}" if stop.requested else "node finished")
