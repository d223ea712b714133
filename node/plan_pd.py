"""A named baseline in the skill model's place: open-loop PD tracking of the plan."""

from __future__ import annotations

import numpy as np

from insactor.controller.target_rate_limit import soft_rate_limit
from insactor.robot import RobotConfig


class PlanPdBaseline:
    """The planned frame's hinge angles (the last of the skill target features) as PD targets,
    ignoring the measured state, under the robot's rate limit as a skill model applies it: no
    feedback and no latent. On a robot whose plans are retargeted it is "open-loop retargeted PD"."""

    name = "baseline:open-loop-pd:plan"

    def __init__(self, robot: RobotConfig):
        self.n_joints = len(robot.joints)
        self.max_step_rad = np.asarray(robot.max_target_step_rad, dtype=float)

    def act(self, current: np.ndarray, target: np.ndarray) -> np.ndarray:
        """PD targets (1, joints) in rad: the target features' hinge angles."""
        return np.array(target[:, -self.n_joints:], dtype=float)

    def limit(self, raw_rad: np.ndarray, last_rad: np.ndarray) -> np.ndarray:
        """`raw_rad` under the robot's rate limit from the last applied targets."""
        return soft_rate_limit(raw_rad, last_rad, self.max_step_rad)
