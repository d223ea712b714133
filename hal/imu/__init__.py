"""IMU drivers for real robots: the orientation, angular velocity and specific force the state
estimator needs (`hal.interface.ImuSource`): a WitMotion on its own serial port, or the OpenCR
sub-controller on a Dynamixel bus (read by `DynamixelHal` in the servos' bus cycle)."""

from __future__ import annotations

from insactor.errors import ConfigError
from insactor.hal.imu.opencr import DRIVER as OPENCR, OpenCrImu, opencr_config
from insactor.hal.imu.witmotion import WitMotionImu, witmotion_config
from insactor.robot import RobotConfig

WITMOTION = "witmotion"
DRIVERS = (WITMOTION, OPENCR)


def robot_imu(robot: RobotConfig) -> WitMotionImu | OpenCrImu | None:
    """The (unopened) IMU driver of the robot config's `[imu]` table; None when it has none."""
    if not robot.imu:
        return None
    driver = robot.imu.get("driver")
    if driver not in DRIVERS:
        raise ConfigError(robot.path, "imu.driver", f"must be one of {', '.join(DRIVERS)}, got {driver!r}")
    if driver == OPENCR:
        return OpenCrImu(opencr_config(robot))
    return WitMotionImu(witmotion_config(robot.imu, str(robot.path)))
