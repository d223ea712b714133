"""Stale data: readings carry each joint's data age and a stale flag; the safety layer faults on
joint or IMU data older than its limits."""

import re
import time

import numpy as np
import pytest

from insactor.hal.can.backend import CanHal
from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.interface import HalState, ImuReading
from insactor.hal.safety import SafetyConfig, SafetyLayer, SafetyState

STALE_AFTER_MS = 50.0
PERIOD_S = 0.1
IMU_AGE_S = 1.0


class OldImu:
    """An IMU source whose driver stopped updating: the same reading, stamped IMU_AGE_S ago."""

    def __init__(self):
        self.stamp_s = time.monotonic() - IMU_AGE_S

    def read_imu(self) -> ImuReading:
        return ImuReading(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 9.81]), self.stamp_s)


@pytest.fixture
def stale_dxl_hal(dxl_robot, chains, bus_settings):
    robot = bus_settings(dxl_robot, {"stale_after_ms": STALE_AFTER_MS})
    hal = DynamixelHal(robot, ports={name: c.port for name, c in chains.items()})
    yield hal
    hal.close()


def knee_servo(chains, robot):
    j = robot.joint("right_knee")
    return robot.joint_names.index("right_knee"), chains[j.bus].servos[j.id]


def test_fresh_dynamixel_reading_has_no_stale_joint(stale_dxl_hal):
    stale_dxl_hal.connect()
    state = stale_dxl_hal.read()
    assert (state.stale.any(), bool((state.age_s < STALE_AFTER_MS / 1000.0).all())) == (False, True)


def test_held_value_of_a_silent_servo_is_flagged_stale_with_its_age(stale_dxl_hal, chains):
    stale_dxl_hal.connect()
    stale_dxl_hal.read()
    k, servo = knee_servo(chains, stale_dxl_hal.robot)
    servo.faults.silent = True
    time.sleep(PERIOD_S)
    state = stale_dxl_hal.read()
    assert (np.flatnonzero(state.stale).tolist(), bool(state.age_s[k] > STALE_AFTER_MS / 1000.0)) == ([k], True)


def test_joint_never_measured_has_infinite_age(stale_dxl_hal, chains):
    stale_dxl_hal.connect()
    k, servo = knee_servo(chains, stale_dxl_hal.robot)
    servo.faults.silent = True
    assert stale_dxl_hal.read().age_s[k] == np.inf


def test_can_read_without_a_command_flags_every_joint_stale(can_robot, can_channels, motors, bus_settings):
    robot = bus_settings(can_robot, {"stale_after_ms": STALE_AFTER_MS})
    hal = CanHal(robot, channels=can_channels, interface="virtual")
    try:
        hal.connect()
        time.sleep(PERIOD_S)
        assert hal.read().stale.all()
    finally:
        hal.close()


def test_old_imu_reading_is_flagged_stale_with_its_age(dxl_robot):
    reading = DynamixelHal(dxl_robot, imu=OldImu()).read_imu()
    assert (reading.stale, reading.age_s == pytest.approx(IMU_AGE_S, abs=0.5)) == (True, True)


def test_safety_layer_faults_on_joint_data_older_than_its_limit(stale_dxl_hal, chains):
    safety = SafetyLayer(stale_dxl_hal, SafetyConfig(max_joint_age_s=STALE_AFTER_MS / 1000.0))
    safety.connect()
    safety.arm()
    k, servo = knee_servo(chains, stale_dxl_hal.robot)
    servo.faults.silent = True
    time.sleep(PERIOD_S)
    safety.read()
    j = stale_dxl_hal.robot.joint("right_knee")
    assert (safety.state, stale_dxl_hal.state) == (SafetyState.FAULT, HalState.DAMPING)
    assert re.fullmatch(rf"stale joint data: 'right_knee' \(bus '{j.bus}' id {j.id}\) \d\.\d{{3}} s old > 0\.050 s", safety.reason)


def test_nothing_passes_after_a_stale_data_fault(stale_dxl_hal, chains):
    safety = SafetyLayer(stale_dxl_hal, SafetyConfig(max_joint_age_s=STALE_AFTER_MS / 1000.0))
    safety.connect()
    safety.arm()
    knee_servo(chains, stale_dxl_hal.robot)[1].faults.silent = True
    time.sleep(PERIOD_S)
    safety.read()
    assert safety.write(stale_dxl_hal.last_targets_rad) is None


def test_safety_layer_faults_on_an_imu_reading_older_than_its_limit(dxl_robot, chains):
    hal = DynamixelHal(dxl_robot, imu=OldImu(), ports={name: c.port for name, c in chains.items()})
    safety = SafetyLayer(hal, SafetyConfig(max_imu_age_s=0.5))
    try:
        safety.connect()
        safety.arm()
        safety.read()
        assert (safety.state, hal.state) == (SafetyState.FAULT, HalState.DAMPING)
        assert re.fullmatch(r"stale IMU data: \d\.\d{3} s old > 0\.500 s", safety.reason)
    finally:
        hal.close()
