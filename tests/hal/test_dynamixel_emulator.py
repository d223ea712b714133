"""The emulated X-series chain, spoken to by the real dynamixel-sdk over a pseudo-terminal."""

import pytest
from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead, GroupSyncRead, GroupSyncWrite, PacketHandler

from insactor.hal.dynamixel.port import LowLatencyPortHandler
from insactor.hal.dynamixel.control_table import BY_NAME, MODEL_NUMBERS
from insactor.hal.emulators import dxl_wire as w
from insactor.hal.emulators.dynamixel_chain import DynamixelChain, EmulatedServo

XM430 = MODEL_NUMBERS["XM430-W350"]
SLOW_REPLY_LATENCY_MS = 50.0  # a ~100 ms reply timeout: the emulator thread may be starved on this shared VM


@pytest.fixture
def bus():
    chain = DynamixelChain([EmulatedServo(1, XM430), EmulatedServo(2, XM430), EmulatedServo(3, XM430)]).start()
    port = LowLatencyPortHandler(chain.port, SLOW_REPLY_LATENCY_MS)
    assert port.openPort() and port.setBaudRate(1_000_000)
    yield chain, port, PacketHandler(2.0)
    port.closePort()
    chain.stop()


def raw_exchange(port, ph, data: bytes):
    """Send raw bytes with the SDK's port and receive one status packet with the SDK's parser."""
    port.clearPort()
    port.writePort(data)
    port.setPacketTimeoutMillis(200)
    return ph.rxPacket(port, False)


def test_crc_of_ping_id_1_matches_the_protocol_document():
    assert w.packet(1, bytes([w.PING]))[-2:] == bytes([0x19, 0x4E])


def test_ping_returns_the_model_number(bus):
    chain, port, ph = bus
    assert ph.ping(port, 2) == (XM430, COMM_SUCCESS, 0)


def test_absent_id_times_out(bus):
    chain, port, ph = bus
    assert ph.ping(port, 9) == (0, COMM_RX_TIMEOUT, 0)


def test_write_then_read_round_trips_a_register(bus):
    chain, port, ph = bus
    assert ph.write4ByteTxRx(port, 1, BY_NAME["goal_position"].address, 3000) == (COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 1, BY_NAME["goal_position"].address) == (3000, COMM_SUCCESS, 0)


def test_values_with_ff_ff_fd_are_byte_stuffed_both_ways(bus):
    chain, port, ph = bus
    ph.write1ByteTxRx(port, 1, BY_NAME["torque_enable"].address, 0)
    value = 0x00FDFFFF
    assert ph.write4ByteTxRx(port, 1, BY_NAME["homing_offset"].address, value) == (COMM_SUCCESS, 0)
    assert ph.read4ByteTxRx(port, 1, BY_NAME["homing_offset"].address) == (value, COMM_SUCCESS, 0)


def test_sync_write_then_sync_read_of_velocity_and_position(bus):
    chain, port, ph = bus
    goals = {1: 1000, 2: 2000, 3: 3000}
    write = GroupSyncWrite(port, ph, BY_NAME["goal_position"].address, 4)
    for i, g in goals.items():
        write.addParam(i, list(g.to_bytes(4, "little")))
    assert write.txPacket() == COMM_SUCCESS
    read = GroupSyncRead(port, ph, BY_NAME["goal_position"].address, 4)
    for i in goals:
        read.addParam(i)
    assert read.txRxPacket() == COMM_SUCCESS
    assert {i: read.getData(i, BY_NAME["goal_position"].address, 4) for i in goals} == goals


def test_bulk_read_returns_each_servos_block(bus):
    chain, port, ph = bus
    read = GroupBulkRead(port, ph)
    read.addParam(1, BY_NAME["model_number"].address, 2)
    read.addParam(3, BY_NAME["firmware_version"].address, 1)
    assert read.txRxPacket() == COMM_SUCCESS
    assert read.getData(1, BY_NAME["model_number"].address, 2) == XM430
    assert read.getData(3, BY_NAME["firmware_version"].address, 1) == BY_NAME["firmware_version"].default


def test_bad_crc_is_answered_with_the_crc_error_code(bus):
    chain, port, ph = bus
    good = w.packet(1, bytes([w.PING]))
    rx, result = raw_exchange(port, ph, good[:-1] + bytes([good[-1] ^ 0x01]))
    assert (result, rx[8], chain.crc_errors) == (COMM_SUCCESS, w.ERR_CRC, 1)


def test_chain_resynchronises_after_a_truncated_packet(bus):
    chain, port, ph = bus
    truncated = w.packet(1, bytes([w.READ]) + (132).to_bytes(2, "little") + (4).to_bytes(2, "little"))[:-3]
    rx, result = raw_exchange(port, ph, truncated + w.packet(2, bytes([w.PING])))
    while result == COMM_SUCCESS and rx[4] != 2:
        rx, result = ph.rxPacket(port, False)
    assert (rx[4], rx[8], rx[9] | rx[10] << 8) == (2, 0, XM430)


def test_unknown_instruction_gets_the_instruction_error(bus):
    chain, port, ph = bus
    rx, result = raw_exchange(port, ph, w.packet(1, bytes([0x7A])))
    assert rx[8] == w.ERR_INSTRUCTION


def test_writing_a_read_only_register_is_an_access_error(bus):
    chain, port, ph = bus
    assert ph.write4ByteTxRx(port, 1, BY_NAME["present_position"].address, 5) == (COMM_SUCCESS, w.ERR_ACCESS)


def test_eeprom_is_locked_while_torque_is_on(bus):
    chain, port, ph = bus
    ph.write1ByteTxRx(port, 1, BY_NAME["torque_enable"].address, 1)
    assert ph.write4ByteTxRx(port, 1, BY_NAME["max_position_limit"].address, 3000) == (COMM_SUCCESS, w.ERR_ACCESS)


def test_goal_beyond_the_position_limit_is_refused_with_data_limit_error(bus):
    chain, port, ph = bus
    ph.write4ByteTxRx(port, 1, BY_NAME["max_position_limit"].address, 3000)
    assert ph.write4ByteTxRx(port, 1, BY_NAME["goal_position"].address, 3001) == (COMM_SUCCESS, w.ERR_DATA_LIMIT)
    assert chain.servos[1].value("goal_position") == 2048


def test_torque_enable_out_of_range_is_a_data_range_error(bus):
    chain, port, ph = bus
    assert ph.write1ByteTxRx(port, 1, BY_NAME["torque_enable"].address, 2) == (COMM_SUCCESS, w.ERR_DATA_RANGE)


def test_hardware_error_sets_the_alert_bit_and_turns_torque_off(bus):
    chain, port, ph = bus
    ph.write1ByteTxRx(port, 1, BY_NAME["torque_enable"].address, 1)
    chain.servos[1].set_value("hardware_error_status", 1 << 5)
    value, result, error = ph.read1ByteTxRx(port, 1, BY_NAME["torque_enable"].address)
    assert (value, result, error) == (0, COMM_SUCCESS, w.ERR_ALERT_BIT)


def test_present_position_follows_the_goal_while_torque_is_on(bus):
    chain, port, ph = bus
    ph.write1ByteTxRx(port, 2, BY_NAME["torque_enable"].address, 1)
    ph.write4ByteTxRx(port, 2, BY_NAME["goal_position"].address, 2500)
    assert ph.read4ByteTxRx(port, 2, BY_NAME["present_position"].address) == (2500, COMM_SUCCESS, 0)
