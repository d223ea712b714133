"""An emulated rig of a simulation that the node steps times the servos' command timeouts (the
Dynamixel Bus Watchdog, the MIT motor timeout) on the simulation's clock: a slow tick in wall time
(a video frame on a slow machine) is no silence on the bus; simulated time without commands is."""

import time

import pytest

from insactor.hal.emulators.plant import MujocoPlant
from insactor.sim.world import World
from insactor.hal.interface import HalFault
from insactor.hal.rig import emulated_rig

TIMEOUT_MS = 300
QUIET_S = 0.6


@pytest.fixture(params=["dynamixel", "can"])
def rig_and_plant(request, dxl_robot_default_read, can_robot, bus_settings):
    robot = (bus_settings(dxl_robot_default_read, {"bus_watchdog_ms": TIMEOUT_MS}) if request.param == "dynamixel"
             else bus_settings(can_robot, {"motor_timeout_ms": float(TIMEOUT_MS)}))
    plant = MujocoPlant(World(robot))
    plant.joints.model.opt.gravity[:] = 0.0
    rig = emulated_rig(robot, plant, simulation_clock=True)
    rig.start()
    rig.hal.connect()
    rig.hal.arm()
    yield rig, plant
    rig.hal.close()
    rig.stop()


def test_a_pause_in_wall_time_alone_is_no_silence_on_the_bus(rig_and_plant):
    rig, _ = rig_and_plant
    time.sleep(QUIET_S)
    rig.hal.write(rig.hal.last_targets_rad)
    rig.hal.read()


def test_simulated_time_without_commands_trips_the_timeout(rig_and_plant):
    rig, plant = rig_and_plant
    plant.step(int(QUIET_S / plant.joints.model.opt.timestep))
    with pytest.raises(HalFault, match=r"no (instruction|command) for \d+ ms"):
        rig.hal.write(rig.hal.last_targets_rad)
