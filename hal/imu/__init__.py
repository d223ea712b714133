"""IMU drivers for real robots: the orientation, angular velocity and specific force the state
estimator needs (`hal.interface.ImuSource`)."""

from __future__ import annotations

from insactor.errors import ConfigError
from insactor.hal.imu.witmotion import WitMotionImu, witmotion_config
from insactor.robot import RobotConfig

DRIVERS = ("witmotion",)


def robot_imu(robot: RobotConfig) -> WitMotionImu | None:
    """The (unopened) IMU driver of the robot config's `[imu]` table; None when it has none."""
    if not robot.imu:
        return None
    driver = robot.imu.get("driver")
    if driver not in DRIVERS:
        raise ConfigError(robot.path, "imu.driver", f"must be one of {', '.join(DRIVERS)}, got {driver!r}")
    return WitMotionImu(witmotion_config(robot.imu, str(robot.path)))
