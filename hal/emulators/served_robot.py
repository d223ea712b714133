"""A robot's Dynamixel chains (and its WitMotion IMU) served on pseudo-terminals, driven by a MuJoCo
plant stepping in real time from the first torque-on: what `insactor emulate dynamixel` runs, and
what tests run the real hardware path of `insactor deploy` against."""

from __future__ import annotations

import threading
import tomllib

from insactor.hal.emulators.dynamixel_chain import DynamixelChain, robot_chains
from insactor.hal.emulators.plant import MujocoPlant
from insactor.hal.hardware_configs import to_toml
from insactor.hal.rig import emulated_imu
from insactor.robot import RobotConfig
from insactor.sim.world import World


class ServedRobot:
    """The plant, one chain per Dynamixel bus, the IMU device (None without `[imu]`) and the physics thread."""

    def __init__(self, robot: RobotConfig):
        self.robot = robot
        self.plant = MujocoPlant(World(robot))
        self.chains: dict[str, DynamixelChain] = robot_chains(robot, self.plant)
        self.imu = emulated_imu(robot, self.plant)
        self._stop = threading.Event()
        self._physics = threading.Thread(target=self.plant.run_realtime, args=(self._stop,), name="physics", daemon=True)

    @property
    def ports(self) -> dict[str, str]:
        """The pty of each bus, by bus name."""
        return {name: c.port for name, c in self.chains.items()}

    def start(self) -> ServedRobot:
        """Serve every chain and the IMU, and start the physics (held until the first torque-on)."""
        for chain in self.chains.values():
            chain.start()
        if self.imu is not None:
            self.imu.start()
        self._physics.start()
        return self

    def stop(self) -> None:
        """Stop the physics, the chains and the IMU."""
        self._stop.set()
        if self._physics.is_alive():
            self._physics.join()
        for chain in self.chains.values():
            chain.stop()
        if self.imu is not None:
            self.imu.stop()

    def config_text(self) -> str:
        """The robot config's TOML with the buses' and the IMU's ports replaced, its offsets file's
        offset_rad put in, and its MJCF path (found without its package) and its retargeting
        character's config path absolute."""
        raw = tomllib.loads(self.robot.path.read_text())
        raw["robot"]["mjcf"] = str(self.robot.mjcf_path)
        if self.robot.retarget is not None:
            raw["retarget"]["character"] = str(self.robot.retarget.character_path)
        for key in ("mjcf_package", "mjcf_extra"):
            raw["robot"].pop(key, None)
        for name, port in self.ports.items():
            raw["buses"][name]["port"] = port
        for joint in raw["joints"]:  # the offsets file's, which the emulated servos have
            if joint["name"] in self.robot.calibrated_joints:
                joint["offset_rad"] = self.robot.joint(joint["name"]).offset_rad
        if self.imu is not None:
            raw["imu"]["port"] = self.imu.port
        return to_toml(raw, f"{self.robot.path.name} on the ports of `insactor emulate dynamixel` (generated; valid while it runs).")
