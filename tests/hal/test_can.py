"""MIT-mode codec bit layout, and the CAN backend against emulated motors on virtual buses."""

import contextlib

import numpy as np
import pytest

from insactor.hal.can.backend import CanHal
from insactor.hal.can.config import MotorArrays, can_buses
from insactor.hal.can.mit import (MitCommand, MitReply, decode_command, decode_reply, encode_command, encode_reply,
                                  from_uint, to_uint)
from insactor.hal.can.profiles import PROFILES
from insactor.hal.emulators.can_motors import robot_motor_buses
from insactor.hal.emulators.plant import MujocoPlant
from insactor.sim.world import World
from insactor.hal.interface import HalState

KATZ = PROFILES["katz-motorcontrol"]


def test_command_bytes_follow_the_bit_layout():
    c = MitCommand(p_rad=12.5, v_rad_s=-65.0, kp=500.0, kd=0.0, t_nm=40.0)
    assert encode_command(c, KATZ.ranges) == bytes([0xFF, 0xFF, 0x00, 0x0F, 0xFF, 0x00, 0x0F, 0xFF])


def test_midpoint_command_encodes_to_half_codes():
    c = MitCommand(p_rad=0.0, v_rad_s=0.0, kp=250.0, kd=2.5, t_nm=0.0)
    assert encode_command(c, KATZ.ranges) == bytes([0x80, 0x00, 0x80, 0x08, 0x00, 0x80, 0x08, 0x00])


def test_reply_bytes_follow_the_bit_layout():
    assert encode_reply(MitReply(7, 12.5, 65.0, -40.0), KATZ.reply, KATZ.ranges) == bytes([7, 0xFF, 0xFF, 0xFF, 0xF0, 0x00, 0x00])


def test_command_round_trips_within_one_code():
    c = MitCommand(1.234, -3.21, 42.0, 1.5, -2.0)
    d = decode_command(encode_command(c, KATZ.ranges), KATZ.ranges)
    assert abs(d.p_rad - c.p_rad) <= 25.0 / 65535
    assert abs(d.v_rad_s - c.v_rad_s) <= 130.0 / 4095


def test_reply_round_trips_the_motor_id_and_position():
    r = decode_reply(encode_reply(MitReply(3, -0.75, 2.0, 1.0), KATZ.reply, KATZ.ranges), KATZ.reply, KATZ.ranges)
    assert r.motor_id == 3
    assert abs(r.p_rad + 0.75) <= 25.0 / 65535


def test_out_of_range_values_saturate_at_the_range_ends():
    assert (to_uint(99.0, -12.5, 12.5, 16), to_uint(-99.0, -12.5, 12.5, 16)) == (65535, 0)


def test_code_ends_decode_to_the_range_ends():
    assert (from_uint(0, -12.5, 12.5, 16), from_uint(65535, -12.5, 12.5, 16)) == (-12.5, 12.5)


def test_connect_reaches_every_motor_and_arm_enters_motor_mode(can_hal, motors):
    can_hal.connect()
    can_hal.arm()
    assert can_hal.state is HalState.ARMED
    assert {m.enabled for bus in motors.values() for m in bus.motors.values()} == {True}


def test_read_returns_the_commanded_positions_on_both_buses(can_hal, eventually):
    can_hal.connect()
    can_hal.arm()
    sent = can_hal.write(np.clip(np.full(28, 0.2), can_hal.lower_rad, can_hal.upper_rad))
    assert eventually(lambda: np.abs(can_hal.read().positions_rad - sent).max() <= 25.0 / 65535)


def test_commands_carry_the_config_gains_through_the_reduction(can_hal, motors, can_robot, eventually):
    can_hal.connect()
    can_hal.arm()
    can_hal.write(can_hal.last_targets_rad)
    j = can_robot.joint("left_knee")
    assert eventually(lambda: len(motors[j.bus].motors[j.id].commands_received) == 2)
    command = motors[j.bus].motors[j.id].commands_received[-1]
    m = next(m for b in can_buses(can_robot) for m in b.motors if m.name == "left_knee")
    assert abs(command.kp * m.reduction**2 - j.kp) <= m.reduction**2 * (m.ranges.kp[1] - m.ranges.kp[0]) / 4095
    assert abs(command.kd * m.reduction**2 - j.kd) <= m.reduction**2 * (m.ranges.kd[1] - m.ranges.kd[0]) / 4095


def test_a_gain_scale_travels_in_the_next_commands_kp_times_it_kd_times_its_square_root(can_hal, motors, can_robot, eventually):
    can_hal.connect()
    can_hal.arm(0.25)
    j = can_robot.joint("left_knee")
    motor = motors[j.bus].motors[j.id]
    m = next(m for b in can_buses(can_robot) for m in b.motors if m.name == "left_knee")
    kp_code, kd_code = (m.ranges.kp[1] - m.ranges.kp[0]) / 4095, (m.ranges.kd[1] - m.ranges.kd[0]) / 4095
    assert eventually(lambda: len(motor.commands_received) == 1)
    assert abs(motor.commands_received[-1].kp - 0.25 * m.motor_kp) <= kp_code
    assert abs(motor.commands_received[-1].kd - 0.5 * m.motor_kd) <= kd_code
    can_hal.set_gain_scale(1.0)
    can_hal.write(can_hal.last_targets_rad)
    assert eventually(lambda: len(motor.commands_received) == 2)
    assert abs(motor.commands_received[-1].kp - m.motor_kp) <= kp_code and abs(motor.commands_received[-1].kd - m.motor_kd) <= kd_code


def test_no_gain_scale_sends_more_than_the_config_gains(can_robot):
    bus = can_buses(can_robot)[0]
    arrays = MotorArrays(bus.motors)
    full = [decode_command(bytes(2) + tail, m.ranges) for m, tail in zip(bus.motors, arrays.hold_tails())]
    for scale in (1e-6, 0.1, 0.5, 0.999):
        for m, tail, most in zip(bus.motors, arrays.hold_tails(scale), full):
            c = decode_command(bytes(2) + tail, m.ranges)
            assert 0.0 <= c.kp <= most.kp and 0.0 <= c.kd <= most.kd


def test_position_commands_never_decode_outside_the_joint_limits(can_hal, motors, can_robot, eventually):
    can_hal.connect()
    can_hal.arm()
    for value in (1e9, -1e9):
        can_hal.write(np.full(28, value))
    assert eventually(lambda: min(len(m.commands_received) for b in motors.values() for m in b.motors.values()) >= 3)
    for b in can_buses(can_robot):
        for m in b.motors:
            lo, hi = sorted(m.motor_rad(q) for q in can_robot.joints[m.joint_index].range_rad)
            ps = [c.p_rad for c in motors[b.settings.name].motors[m.id].commands_received]
            assert lo <= min(ps) and max(ps) <= hi


@pytest.fixture
def damped_chest_motor(can_hal, motors, can_robot):
    """The CAN HAL connected, armed and damped, and the emulated chest_pitch motor."""
    can_hal.connect()
    can_hal.arm()
    can_hal.damp()
    j = can_robot.joint("chest_pitch")
    return can_hal, motors[j.bus].motors[j.id]


def test_damp_sends_zero_stiffness_with_damping(damped_chest_motor, eventually):
    _, motor = damped_chest_motor
    assert eventually(lambda: bool(motor.commands_received) and motor.commands_received[-1].kp == 0.0)
    assert motor.commands_received[-1].kd > 0.0


@contextlib.contextmanager
def connected_can_hal(robot, plant, channels):
    """A connected CanHal on started motor emulators that drive `plant`; closes both on leaving."""
    buses = robot_motor_buses(robot, plant, channels)
    for b in buses.values():
        b.start()
    hal = CanHal(robot, channels=channels, interface="virtual")
    try:
        hal.connect()
        yield hal
    finally:
        hal.close()
        for b in buses.values():
            b.stop()


@pytest.fixture
def floating_plant_hal(can_robot, can_channels):
    """An armed CanHal on motors driving a weightless humanoid in mid-air (the replies to arming's
    hold command already read, so the next read answers the next write), the plant, and the index
    and mid-range target of its left elbow."""
    plant = MujocoPlant(World(can_robot))
    plant.joints.model.opt.gravity[:] = 0.0
    plant.joints.data.qpos[2] = 10.0
    with connected_can_hal(can_robot, plant, can_channels) as hal:
        hal.arm()
        hal.read()
        k = can_robot.joint_names.index("left_elbow")
        targets = hal.last_targets_rad.copy()
        targets[k] = 0.5 * (hal.lower_rad[k] + hal.upper_rad[k])
        yield hal, plant, k, targets


def test_mujoco_driven_motor_moves_the_simulated_joint(floating_plant_hal):
    hal, plant, k, targets = floating_plant_hal
    for _ in range(30):
        hal.write(targets)
        hal.read()
        plant.step(16)
    assert abs(hal.read().positions_rad[k] - targets[k]) < 0.02


def test_a_read_after_the_physics_moved_reports_where_the_joint_is_now(floating_plant_hal):
    hal, plant, k, targets = floating_plant_hal
    hal.write(targets)
    before = hal.read().positions_rad[k]
    plant.step(16)
    now = plant.joints.positions_rad()[k]
    assert abs(now - before) > 0.05
    assert abs(hal.read().positions_rad[k] - now) < 1e-3


def test_a_late_duplicate_reply_in_the_queue_does_not_pass_for_the_present_state(floating_plant_hal, can_robot, can_channels):
    import can

    hal, plant, k, targets = floating_plant_hal
    hal.write(targets)
    hal.read()
    joint = can_robot.joints[k]
    m = next(m for b in can_buses(can_robot) for m in b.motors if m.joint_index == k)
    stale = encode_reply(MitReply(joint.id, 0.0, 0.0, 0.0), m.profile.reply, m.ranges)
    with can.Bus(interface="virtual", channel=can_channels[joint.bus]) as wire:
        wire.send(can.Message(arbitration_id=m.reply_arbitration_id, data=stale, is_extended_id=False))
        plant.step(16)
        now = plant.joints.positions_rad()[k]
        assert abs(hal.read().positions_rad[k] - now) < 1e-3


def test_after_damp_a_read_asks_with_the_damping_command(damped_chest_motor, eventually):
    can_hal, motor = damped_chest_motor
    can_hal.read()
    received = len(motor.commands_received)
    can_hal.read()
    assert eventually(lambda: len(motor.commands_received) > received)
    assert (motor.commands_received[-1].kp, motor.commands_received[-1].kd > 0.0) == (0.0, True)


def test_zero_motors_makes_the_present_angle_the_motor_zero(can_robot, can_channels):
    plant = MujocoPlant(World(can_robot))
    k = can_robot.joint_names.index("left_knee")
    plant.joints.data.qpos[plant.joints.index.qpos_adr[k]] = 0.3
    with connected_can_hal(can_robot, plant, can_channels) as hal:
        assert abs(hal.read().positions_rad[k] - 0.3) <= 25.0 / 65535
        hal.zero_motors()
        assert abs(hal.read().positions_rad[k]) <= 25.0 / 65535


def test_vectorised_commands_equal_the_reference_encoder(can_robot):
    bus = can_buses(can_robot)[0]
    arrays = MotorArrays(bus.motors)
    targets = np.array([0.5 * (can_robot.joints[m.joint_index].range_rad[0] + can_robot.joints[m.joint_index].range_rad[1])
                        for m in bus.motors])
    reference = [encode_command(MitCommand(m.motor_rad(q), 0.0, m.motor_kp, m.motor_kd, 0.0), m.ranges)
                 for m, q in zip(bus.motors, targets)]
    assert arrays.commands(targets, arrays.hold_tails()) == reference


def test_vectorised_reply_decoding_equals_the_reference_decoder(can_robot):
    bus = can_buses(can_robot)[1]
    arrays = MotorArrays(bus.motors)
    codes = np.arange(len(bus.motors)) * 4000 + 1000
    reference = [m.joint_rad(from_uint(int(c), *m.ranges.p_rad, 16)) for m, c in zip(bus.motors, codes)]
    assert arrays.joint_rad(codes).tolist() == reference
