"""Fixtures: the hardware robot configs, started emulators, and HAL backends connected to them."""

from __future__ import annotations

import itertools

import pytest

from insactor.hal.can.backend import CanHal
from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.emulators.can_motors import robot_motor_buses
from insactor.hal.emulators.dynamixel_chain import robot_chains
from insactor.robot import builtin_robot_path, load_robot

_channel_numbers = itertools.count()


@pytest.fixture(scope="session")
def dxl_robot():
    return load_robot(builtin_robot_path("humanoid_dynamixel"))


@pytest.fixture(scope="session")
def can_robot():
    return load_robot(builtin_robot_path("humanoid_can"))


@pytest.fixture
def chains(dxl_robot):
    """Started plant-less Dynamixel chains, one per bus of the Dynamixel humanoid."""
    started = robot_chains(dxl_robot)
    for c in started.values():
        c.start()
    yield started
    for c in started.values():
        c.stop()


@pytest.fixture
def dxl_hal(dxl_robot, chains):
    """A DynamixelHal on the emulated chains (not yet connected)."""
    hal = DynamixelHal(dxl_robot, ports={name: c.port for name, c in chains.items()})
    yield hal
    hal.close()


@pytest.fixture
def can_channels(can_robot):
    """Fresh virtual channel names per test, by bus name."""
    n = next(_channel_numbers)
    return {name: f"test-{name}-{n}" for name in can_robot.buses}


@pytest.fixture
def motors(can_robot, can_channels):
    """Started plant-less MIT motor emulators on the virtual channels."""
    started = robot_motor_buses(can_robot, channels=can_channels)
    for m in started.values():
        m.start()
    yield started
    for m in started.values():
        m.stop()


@pytest.fixture
def can_hal(can_robot, can_channels, motors):
    """A CanHal on the emulated motors (not yet connected)."""
    hal = CanHal(can_robot, channels=can_channels, interface="virtual")
    yield hal
    hal.close()
