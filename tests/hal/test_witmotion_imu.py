"""The WitMotion IMU driver: packets, resynchronisation, the driver over a pty against the emulated
device on a MuJoCo plant, mounting, and the config table."""

import contextlib
import threading

import mujoco
import numpy as np
import pytest

from insactor.errors import ConfigError, UserError
from insactor.hal.emulators.plant import MujocoPlant
from insactor.sim.world import World
from insactor.hal.emulators.witmotion_imu import WitMotionEmulator
from insactor.hal.imu import robot_imu
from insactor.hal.imu.witmotion import (
    ACCEL, GYRO, QUAT, PacketParser, WitMotionConfig, WitMotionImu, encode_packet, encode_reading, witmotion_config,
)
from insactor.hal.interface import ImuReading
from insactor.robot import load_robot
from insactor.sim.rotations import axis_angle_to_quat, quat_mul

QUAT_STEP = 1 / 32768
GYRO_STEP_RAD_S = np.radians(2000 / 32768)
ACCEL_STEP_M_S2 = 16 * 9.80665 / 32768


@pytest.fixture
def plant():
    """The humanoid tipped 0.3 rad about x and spinning, so every IMU channel is non-trivial."""
    robot = load_robot()
    plant = MujocoPlant(World(robot))
    data = plant.joints.data
    data.qpos[2] = 1.2
    data.qpos[3:7] = axis_angle_to_quat(np.array([1.0, 0.0, 0.0]), np.array(0.3))
    data.qvel[3:6] = [0.5, -1.0, 2.0]
    mujoco.mj_forward(plant.joints.model, data)
    return plant


FIRST_READING_TIMEOUT_MS = 200


@contextlib.contextmanager
def emulated(plant, mount_rpy_deg=(0.0, 0.0, 0.0), period_s=0.005):
    """An emulated device streaming every `period_s` on a pty and the driver for it, opened; both
    closed after. A stream slower than the driver's first-reading timeout gets one packet set
    published 50 ms into `open()` (which flushes the port first)."""
    config = WitMotionConfig(port="", mount_rpy_deg=mount_rpy_deg)
    emulator = WitMotionEmulator(plant, config.mount_quat_wxyz, period_s=period_s).start()
    imu = WitMotionImu(WitMotionConfig(port=emulator.port, mount_rpy_deg=mount_rpy_deg,
                                       first_reading_timeout_ms=FIRST_READING_TIMEOUT_MS))
    timer = threading.Timer(0.05, emulator.publish) if period_s * 1000.0 > FIRST_READING_TIMEOUT_MS else None
    try:
        if timer is not None:
            timer.start()
        imu.open()
        if timer is not None:
            timer.join()
        yield emulator, imu
    finally:
        imu.close()
        emulator.stop()


def test_a_packet_is_header_kind_four_int16_and_the_low_byte_of_the_sum():
    packet = encode_packet(QUAT, (32767, -2, 0, 256))
    assert packet == bytes([0x55, 0x59, 0xFF, 0x7F, 0xFE, 0xFF, 0x00, 0x00, 0x00, 0x01, (0x55 + 0x59 + 0xFF + 0x7F + 0xFE + 0xFF + 0x01) & 0xFF])


def test_the_parser_skips_garbage_and_a_corrupt_packet_and_keeps_the_rest():
    good = encode_packet(GYRO, (1, 2, 3, 4))
    bad = bytearray(encode_packet(ACCEL, (5, 6, 7, 8)))
    bad[4] ^= 0x10
    parser = PacketParser()
    packets = parser.feed(b"\x00\x13" + bytes(bad) + good[:6]) + parser.feed(good[6:])
    assert packets == [(GYRO, (1, 2, 3, 4))]
    assert parser.bad_checksums == 1


def test_a_reading_survives_encoding_within_one_count_of_each_scale():
    reading = ImuReading(np.array([0.9, 0.1, -0.3, 0.3]) / np.linalg.norm([0.9, 0.1, -0.3, 0.3]),
                         np.array([1.0, -2.0, 3.0]), np.array([0.5, -1.0, 9.81]), 0.0)
    values = dict(PacketParser().feed(encode_reading(reading)))
    assert np.abs(np.array(values[QUAT]) / 32768 - reading.quat_wxyz).max() <= QUAT_STEP
    assert np.abs(np.radians(np.array(values[GYRO][:3]) / 32768 * 2000) - reading.gyro_rad_s).max() <= GYRO_STEP_RAD_S
    assert np.abs(np.array(values[ACCEL][:3]) / 32768 * 16 * 9.80665 - reading.accel_m_s2).max() <= ACCEL_STEP_M_S2


def test_the_driver_reads_the_plants_orientation_and_rate_through_the_pty(plant):
    with emulated(plant) as (_, imu):
        got, truth = imu.read_imu(), plant.read_imu()
        assert np.abs(got.quat_wxyz - truth.quat_wxyz).max() < 2 * QUAT_STEP
        assert np.abs(got.gyro_rad_s - truth.gyro_rad_s).max() <= GYRO_STEP_RAD_S


def test_the_velocity_integral_through_the_pty_changes_as_the_plants_velocity(plant):
    with emulated(plant, mount_rpy_deg=(0.0, 90.0, 30.0)) as (emulator, imu):
        before, truth_before = imu.read_imu().velocity_integral_m_s, plant.read_imu().velocity_integral_m_s
        plant.after_step.append(emulator.publish)
        for _ in range(10):
            plant.step(16)
        after, truth_after = imu.read_imu().velocity_integral_m_s, plant.read_imu().velocity_integral_m_s
        assert truth_after[2] - truth_before[2] < -1.0
        assert np.abs((after - before) - (truth_after - truth_before)).max() < 0.01


def test_no_acceleration_is_sent_while_the_physics_stands_still(plant):
    with emulated(plant) as (emulator, imu):
        before = imu.read_imu().velocity_integral_m_s
        emulator.publish()
        emulator.publish()
        assert np.array_equal(imu.read_imu().velocity_integral_m_s, before)


def test_a_sensor_mounted_turned_still_reports_the_body_frame(plant):
    with emulated(plant, mount_rpy_deg=(0.0, 90.0, 30.0)) as (_, imu):
        got, truth = imu.read_imu(), plant.read_imu()
        assert np.abs(got.quat_wxyz - truth.quat_wxyz).max() < 4 * QUAT_STEP
        assert np.abs(got.gyro_rad_s - truth.gyro_rad_s).max() < 2 * GYRO_STEP_RAD_S


def test_the_mount_quaternion_is_roll_then_pitch_then_yaw():
    q = WitMotionConfig(port="x", mount_rpy_deg=(90.0, 0.0, 90.0)).mount_quat_wxyz
    expected = quat_mul(axis_angle_to_quat(np.array([0.0, 0.0, 1.0]), np.array(np.pi / 2)),
                        axis_angle_to_quat(np.array([1.0, 0.0, 0.0]), np.array(np.pi / 2)))
    assert np.allclose(q, expected)


def test_without_new_packets_the_reading_keeps_its_stamp_so_it_ages(plant):
    with emulated(plant, period_s=60.0) as (emulator, imu):
        first = imu.read_imu().stamp_s
        assert imu.read_imu().stamp_s == first
        emulator.publish()
        assert imu.read_imu().stamp_s > first


def test_a_corrupt_packet_set_leaves_the_last_good_quaternion(plant):
    with emulated(plant, period_s=60.0) as (emulator, imu):
        before = imu.read_imu()
        emulator.corrupt_next()
        emulator.publish()
        after = imu.read_imu()
        assert imu.parser.bad_checksums > 0
        assert after.stamp_s > before.stamp_s and np.array_equal(after.quat_wxyz, before.quat_wxyz)


def test_a_silent_port_is_refused_with_its_name(plant):
    emulator = WitMotionEmulator(plant)
    imu = WitMotionImu(WitMotionConfig(port=emulator.port, first_reading_timeout_ms=200))
    try:
        with pytest.raises(UserError, match=f"no WitMotion quaternion packets on {emulator.port} within 200 ms"):
            imu.open()
    finally:
        emulator.stop()


def test_a_missing_port_is_refused_with_its_name():
    imu = WitMotionImu(WitMotionConfig(port="/dev/no-such-imu"))
    with pytest.raises(UserError, match="imu.port /dev/no-such-imu: cannot open it"):
        imu.open()


@pytest.mark.parametrize("table, field", [
    ({"driver": "witmotion"}, "imu.port"),
    ({"driver": "witmotion", "port": "/dev/ttyUSB2", "baudrate": -1}, "imu.baudrate"),
    ({"driver": "witmotion", "port": "/dev/ttyUSB2", "mount_rpy_deg": [0, 90]}, "imu.mount_rpy_deg"),
    ({"driver": "witmotion", "port": "/dev/ttyUSB2", "rate": 200}, "imu.rate"),
    ({"driver": "witmotion", "port": "/dev/ttyUSB2", "output_rate_hz": 0}, "imu.output_rate_hz"),
])
def test_a_bad_imu_table_names_the_field(table, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        witmotion_config(table, "robot.toml")


def test_an_unknown_driver_names_the_field():
    robot = load_robot()
    robot = type(robot)(**{**robot.__dict__, "imu": {"driver": "bno055", "port": "/dev/ttyUSB2"}})
    with pytest.raises(ConfigError, match=r"imu\.driver"):
        robot_imu(robot)
