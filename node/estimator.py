"""State estimation for hardware: the skill controller needs the full root state, servos give only
joint angles and rates, the IMU the pelvis orientation and angular velocity.

Per reading, on the robot's own MuJoCo model (kinematics only, no physics):
- root orientation = the IMU's orientation (the IMU site sits on the pelvis, axes aligned);
- root height: the hinge angles are applied with the root at height 0, and the root is raised until
  the lowest corner of the lower foot box touches the floor (z = 0);
- root x, y by leg odometry: the lower foot is taken as standing still, so the root moves by the
  opposite of that foot's motion relative to the root since the last reading;
- root linear velocity by leg kinematics: the lower foot's lowest corner is taken as standing still,
  so the root moves at the opposite of that point's velocity with the root's own linear velocity
  set to zero (its Jacobian times the joint rates and the gyro). An earlier version differenced
  consecutive odometry positions; that velocity jumped at every change of stance foot, and the
  skill model fell within a second on it where it walked 8 m on the true state;
- root angular velocity: the IMU's gyro (body frame, as MuJoCo's free joint has it);
- hinge angles and rates: the servos' readings.
Errors against the sim's true state are in tests/node/test_estimator.py and docs/node.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from insactor.hal.interface import ImuReading, JointState
from insactor.robot import RobotConfig
from insactor.sim.model import build_model, model_index
from insactor.sim.world import FallStatus, fall_status_of

FOOT_BODIES = ("left_foot", "right_foot")
BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)


@dataclass(frozen=True)
class Estimate:
    """Estimated robot joint coordinates: qpos (35) and qvel (34), root first."""

    qpos: np.ndarray
    qvel: np.ndarray


class StateEstimator:
    """Root state from joint readings and the IMU; `data` and `index` hold the estimated kinematics
    (so `controller.skill_features.body_pos_heading(estimator)` works on it as on a World)."""

    def __init__(self, robot: RobotConfig, start_xy: tuple[float, float] = (0.0, 0.0)):
        self.robot = robot
        self.model = build_model(robot)
        self.data = mujoco.MjData(self.model)
        self.index = model_index(self.model, robot)
        self.root_xy = np.asarray(start_xy, dtype=float)
        self._foot_geoms = [self._foot_geom(name) for name in FOOT_BODIES]
        self._foot_bodies = [int(self.model.geom_bodyid[g]) for g in self._foot_geoms]
        self._jacp = np.zeros((3, self.model.nv))
        self._last_feet_rel: np.ndarray | None = None

    def _foot_geom(self, body: str) -> int:
        body_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        geoms = [g for g in range(self.model.ngeom) if self.model.geom_bodyid[g] == body_id]
        return geoms[0]

    def _feet_lowest(self) -> tuple[np.ndarray, np.ndarray]:
        """World position of the lowest corner of each foot box (2, 3), and each foot geom's centre."""
        lowest, centres = [], []
        for g in self._foot_geoms:
            corners = self.data.geom_xpos[g] + (BOX_CORNERS * self.model.geom_size[g]) @ self.data.geom_xmat[g].reshape(3, 3).T
            lowest.append(corners[np.argmin(corners[:, 2])])
            centres.append(self.data.geom_xpos[g].copy())
        return np.asarray(lowest), np.asarray(centres)

    def update(self, joints: JointState, imu: ImuReading) -> Estimate:
        """The estimate for one reading (call once per control tick)."""
        q = self.data.qpos
        q[0:3] = 0.0
        q[3:7] = np.asarray(imu.quat_wxyz, dtype=float) / np.linalg.norm(imu.quat_wxyz)
        q[self.index.qpos_adr] = joints.positions_rad
        mujoco.mj_kinematics(self.model, self.data)
        lowest, centres = self._feet_lowest()
        stance = int(np.argmin(lowest[:, 2]))
        height = -float(lowest[stance, 2])
        feet_rel = centres[:, :2]
        if self._last_feet_rel is not None:
            self.root_xy = self.root_xy + (self._last_feet_rel[stance] - feet_rel[stance])
        self._last_feet_rel = feet_rel
        q[0:3] = (self.root_xy[0], self.root_xy[1], height)
        v = self.data.qvel
        v[0:3] = 0.0
        v[3:6] = imu.gyro_rad_s
        v[self.index.qvel_adr] = joints.velocities_rad_s
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        contact_point = lowest[stance] + q[0:3]
        mujoco.mj_jac(self.model, self.data, self._jacp, None, contact_point, self._foot_bodies[stance])
        v[0:3] = -(self._jacp @ v)
        return Estimate(q[:35].copy(), v[:34].copy())

    def fall_status(self) -> FallStatus:
        """The robot config's fall test on the estimated pose."""
        return fall_status_of(self.robot, self.data, self.index)
