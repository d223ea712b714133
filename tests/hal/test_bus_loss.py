"""Bus loss on Dynamixel: a pulled adapter (EIO), EIO mid-packet, a vanished device, a port that will
not reopen. Each ends with the HAL in FAULT, the reachable buses damped and torque off (read back
from the emulated servos' registers) and the unreachable ones named."""

import pytest

from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.interface import HalFault, HalState
from insactor.hal.safety import SafetyLayer, SafetyState


def registers(chain, name):
    chain.settle()
    return {s.value(name) for s in chain.servos.values()}


def running_safety(hal):
    safety = SafetyLayer(hal)
    safety.connect()
    safety.arm()
    safety.write(hal.last_targets_rad)
    return safety


def lose_by_reading(safety):
    with pytest.raises(HalFault) as info:
        for _ in range(5):
            safety.read()
            safety.write(safety.hal.last_targets_rad)
    return str(info.value)


@pytest.mark.parametrize("lost", ["upper", "lower"])
def test_a_pulled_adapter_faults_naming_its_bus_and_the_other_bus_ends_torque_off(dxl_hal, chains, lost):
    safety = running_safety(dxl_hal)
    chains[lost].unplug()
    message = lose_by_reading(safety)
    assert message.startswith(f"bus {lost!r}: serial port error:") and "Input/output error" in message
    assert (dxl_hal.state, safety.state) == (HalState.FAULT, SafetyState.FAULT)
    survivor = next(c for name, c in chains.items() if name != lost)
    assert registers(survivor, "position_p_gain") == {0}
    safety.shutdown("test")
    assert registers(survivor, "torque_enable") == {0}
    assert list(dxl_hal.unreachable) == [lost]
    assert safety.reason.endswith(f"torque off not confirmed on bus {lost!r} ({dxl_hal.unreachable[lost]})")
    assert dxl_hal.state is HalState.DISCONNECTED


def test_eio_in_the_middle_of_a_status_packet_loses_the_bus_and_the_other_ends_torque_off(dxl_hal, chains):
    safety = running_safety(dxl_hal)
    chains["lower"].unplug(after_bytes=7)
    message = lose_by_reading(safety)
    assert message.startswith("bus 'lower': ")
    safety.shutdown("test")
    assert registers(chains["upper"], "torque_enable") == {0}
    assert list(dxl_hal.unreachable) == ["lower"]


def test_every_bus_lost_still_ends_closed_with_both_buses_named(dxl_hal, chains):
    safety = running_safety(dxl_hal)
    for chain in chains.values():
        chain.unplug()
    lose_by_reading(safety)
    safety.shutdown("test")
    assert (safety.state, dxl_hal.state) == (SafetyState.CLOSED, HalState.DISCONNECTED)
    assert sorted(dxl_hal.unreachable) == ["lower", "upper"]
    assert "bus 'upper'" in safety.reason and "bus 'lower'" in safety.reason


def test_a_lost_bus_is_not_written_to_again(dxl_hal, chains):
    safety = running_safety(dxl_hal)
    chains["upper"].unplug()
    lose_by_reading(safety)
    sent_before = sum(chains["lower"].instructions.values())
    with pytest.raises(HalFault, match="bus 'upper': serial port error"):
        dxl_hal.torque_off()
    chains["lower"].settle()
    assert sum(chains["lower"].instructions.values()) > sent_before
    assert registers(chains["lower"], "torque_enable") == {0}


def test_a_bus_lost_while_writing_goals_faults_and_the_other_ends_torque_off(dxl_hal, chains):
    safety = running_safety(dxl_hal)
    chains["upper"].unplug()
    with pytest.raises(HalFault, match="bus 'upper': serial port error"):
        for _ in range(5):
            dxl_hal.write(dxl_hal.last_targets_rad)
    safety.shutdown("test")
    assert registers(chains["lower"], "torque_enable") == {0}


def test_a_device_that_vanished_before_connect_faults_naming_the_bus_and_its_port(dxl_robot, chains):
    ports = {name: c.port for name, c in chains.items()}
    ports["lower"] = "/dev/insactor-no-such-adapter"
    hal = DynamixelHal(dxl_robot, ports=ports)
    with pytest.raises(HalFault, match="bus 'lower': serial port error: .*/dev/insactor-no-such-adapter"):
        hal.connect()
    hal.close()
    assert hal.state is HalState.DISCONNECTED
    assert registers(chains["upper"], "torque_enable") == {0}


def test_a_port_that_will_not_reopen_after_a_loss_fails_connect_again(dxl_hal, chains):
    safety = running_safety(dxl_hal)
    chains["lower"].unplug()
    lose_by_reading(safety)
    safety.shutdown("test")
    with pytest.raises(HalFault, match="bus 'lower': serial port error"):
        dxl_hal.connect()
    dxl_hal.close()
    assert registers(chains["upper"], "torque_enable") == {0}
