"""Fault scenarios against the emulators, each with its documented response (docs/hal.md)."""

import re
import time

import numpy as np
import pytest

from insactor.hal.interface import HalFault, HalState, HalStateError
from insactor.hal.safety import SafetyLayer, SafetyState

PERSISTENT = 10**6


def running(hal):
    hal.connect()
    hal.arm()
    hal.write(hal.last_targets_rad)
    return hal.last_targets_rad.copy()


def where(robot, name="right_knee"):
    """How a fault message names the joint's servo: "bus 'B' id N"."""
    j = robot.joint(name)
    return f"bus {j.bus!r} id {j.id}"


def knee(chains, robot):
    j = robot.joint("right_knee")
    return robot.joint_names.index("right_knee"), chains[j.bus].servos[j.id]


def fault_of(hal, cycles=5):
    """The fault message after up to `cycles` control cycles (write, then read)."""
    with pytest.raises(HalFault) as info:
        for _ in range(cycles):
            hal.write(hal.last_targets_rad)
            hal.read()
    return str(info.value)


# Dynamixel


def test_servo_not_answering_at_connect_faults_naming_it(dxl_hal, chains, dxl_robot):
    _, servo = knee(chains, dxl_robot)
    servo.faults.silent = True
    with pytest.raises(HalFault) as info:
        dxl_hal.connect()
    assert str(info.value) == f"{where(dxl_robot)}: no answer to ping ([TxRxResult] There is no status packet!, 3 tries)"


@pytest.mark.parametrize("fault", ["missing_replies", "bad_crc_replies"])
def test_one_missing_or_corrupt_reply_is_retried_within_the_cycle(dxl_hal, chains, dxl_robot, fault):
    held = running(dxl_hal)
    k, servo = knee(chains, dxl_robot)
    setattr(servo.faults, fault, 1)
    assert np.abs(dxl_hal.read().positions_rad[k] - held[k]) <= np.pi / 4096


def test_servo_not_answering_mid_run_faults_after_three_cycles(dxl_hal, chains, dxl_robot):
    running(dxl_hal)
    _, servo = knee(chains, dxl_robot)
    servo.faults.silent = True
    assert fault_of(dxl_hal) == f"{where(dxl_robot)}: no status packet (timeout) (3 cycles in a row)"


def test_persistent_crc_errors_fault_and_damp_the_others(dxl_hal, chains, dxl_robot):
    running(dxl_hal)
    _, servo = knee(chains, dxl_robot)
    servo.faults.bad_crc_replies = PERSISTENT
    assert fault_of(dxl_hal) == f"{where(dxl_robot)}: corrupt status packet (bad CRC or truncated) (3 cycles in a row)"
    assert dxl_hal.state is HalState.FAULT
    for c in chains.values():
        c.settle()
    assert {s.value("position_p_gain") for c in chains.values() for s in c.servos.values()} == {0}


def test_one_truncated_reply_is_retried_within_the_cycle(dxl_hal, chains, dxl_robot):
    held = running(dxl_hal)
    k, servo = knee(chains, dxl_robot)
    servo.faults.truncated_replies = 1
    state = dxl_hal.read()
    assert np.abs(state.positions_rad - held).max() <= np.pi / 4096


def test_persistent_truncated_replies_fault(dxl_hal, chains, dxl_robot):
    running(dxl_hal)
    _, servo = knee(chains, dxl_robot)
    servo.faults.truncated_replies = PERSISTENT
    assert fault_of(dxl_hal) == f"{where(dxl_robot)}: corrupt status packet (bad CRC or truncated) (3 cycles in a row)"


def test_hardware_error_bit_faults_at_once_with_the_named_error(dxl_hal, chains, dxl_robot):
    running(dxl_hal)
    _, servo = knee(chains, dxl_robot)
    servo.set_value("hardware_error_status", (1 << 5) | (1 << 2))
    assert fault_of(dxl_hal, cycles=1) == f"{where(dxl_robot)}: hardware error: overheating error, overload error"


def test_servo_vanishing_mid_run_faults_and_the_rest_are_damped(dxl_hal, chains, dxl_robot):
    running(dxl_hal)
    dxl_hal.read()
    chains["lower"].remove(dxl_robot.joint("right_knee").id)
    assert fault_of(dxl_hal) == f"{where(dxl_robot)}: no status packet (timeout) (3 cycles in a row)"
    chains["lower"].settle()
    assert {s.value("position_p_gain") for s in chains["lower"].servos.values()} == {0}


def test_reply_from_the_wrong_id_is_never_taken_as_that_ids_data(dxl_hal, chains, dxl_robot):
    held = running(dxl_hal)
    _, servo = knee(chains, dxl_robot)
    j = dxl_robot.joint("right_knee")
    servo.faults.reply_as_id = j.id + 1
    other = next(i for i, o in enumerate(dxl_robot.joints) if o.bus == j.bus and o.id == j.id + 1)
    assert dxl_hal.read().positions_rad[other] == pytest.approx(held[other], abs=np.pi / 4096)


def test_persistent_reply_from_the_wrong_id_faults_naming_both_ids(dxl_hal, chains, dxl_robot):
    running(dxl_hal)
    _, servo = knee(chains, dxl_robot)
    servo.faults.reply_as_id = dxl_robot.joint("right_knee").id + 1
    assert fault_of(dxl_hal) == f"{where(dxl_robot)}: reply from wrong id {dxl_robot.joint('right_knee').id + 1} (3 cycles in a row)"


def test_persistent_fault_reaches_the_safety_layer_as_its_reason(dxl_hal, chains, dxl_robot):
    safety = SafetyLayer(dxl_hal)
    safety.connect()
    safety.arm()
    _, servo = knee(chains, dxl_robot)
    servo.faults.silent = True
    with pytest.raises(HalFault):
        for _ in range(5):
            safety.read()
            safety.write(dxl_hal.last_targets_rad)
    assert (safety.state, safety.reason) == (SafetyState.FAULT, f"{where(dxl_robot)}: no status packet (timeout) (3 cycles in a row)")


def test_shutdown_after_a_fault_closes_cleanly_and_keeps_the_cause(dxl_hal, chains, dxl_robot):
    safety = SafetyLayer(dxl_hal)
    safety.connect()
    safety.arm()
    knee(chains, dxl_robot)[1].set_value("hardware_error_status", 1 << 5)
    with pytest.raises(HalFault):
        safety.read()
    safety.shutdown()
    assert (safety.state, dxl_hal.state, safety.reason) == (
        SafetyState.CLOSED, HalState.DISCONNECTED, f"{where(dxl_robot)}: hardware error: overload error")


# CAN


def can_motor(motors, robot, name="right_knee"):
    j = robot.joint(name)
    return robot.joint_names.index(name), motors[j.bus].motors[j.id]


def test_one_lost_can_reply_is_recovered_by_resending(can_hal, motors, can_robot):
    held = running(can_hal)
    k, motor = can_motor(motors, can_robot)
    motor.faults.drop_replies = 1
    assert abs(can_hal.read().positions_rad[k] - held[k]) <= 25.0 / 65535


def test_persistent_can_frame_loss_faults_and_damps_the_others(can_hal, motors, can_robot, eventually):
    running(can_hal)
    _, motor = can_motor(motors, can_robot)
    motor.faults.mute = True
    assert fault_of(can_hal) == f"{where(can_robot)}: no reply to the command (frame loss, 3 cycles in a row)"
    _, other = can_motor(motors, can_robot, "chest_pitch")
    assert eventually(lambda: other.commands_received[-1].kp == 0.0)


def test_emulated_motor_goes_limp_after_its_command_timeout(can_hal, motors, can_robot):
    running(can_hal)
    _, motor = can_motor(motors, can_robot)
    time.sleep(2.0 * motor.timeout_s)
    assert motor.limp


def test_command_gap_beyond_the_motor_timeout_faults_and_the_message_names_the_recovery(can_hal, motors, can_robot, eventually):
    held = running(can_hal)
    _, motor = can_motor(motors, can_robot)
    time.sleep(2.0 * motor.timeout_s)
    with pytest.raises(HalFault) as info:
        can_hal.write(held)
    assert re.fullmatch(r"bus 'can_upper': no command for \d+ ms > motor timeout 300 ms: "
                        r"the motors went limp; close, reconnect and arm to resume", str(info.value))
    with pytest.raises(HalStateError):
        can_hal.arm()
    can_hal.close()
    can_hal.connect()
    can_hal.arm()
    can_hal.write(held)
    assert can_hal.state is HalState.RUNNING and eventually(lambda: not motor.limp)


def test_can_bus_error_frames_fault_the_bus(can_hal, motors):
    running(can_hal)
    motors["can_upper"].send_error_frames(PERSISTENT)
    assert fault_of(can_hal) == "bus 'can_upper': CAN bus error: error frames in 3 reads in a row"
