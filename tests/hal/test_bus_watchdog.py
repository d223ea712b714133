"""The Dynamixel Bus Watchdog (address 98): configured per bus, written on arm, cleared on disarm,
and emulated like an X-series servo (stop and hold when the host goes quiet)."""

import re
import time

import pytest
from dynamixel_sdk import COMM_SUCCESS, PacketHandler

from insactor.errors import ConfigError
from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.dynamixel.config import dynamixel_buses
from insactor.hal.dynamixel.control_table import BY_NAME, MODEL_NUMBERS
from insactor.hal.dynamixel.port import LowLatencyPortHandler
from insactor.hal.emulators import dxl_wire as w
from insactor.hal.emulators.dynamixel_chain import DynamixelChain, EmulatedServo, robot_chains
from insactor.hal.emulators.plant import MujocoPlant
from insactor.sim.world import World
from insactor.hal.interface import HalFault

WATCHDOG_MS = 300
QUIET_S = 0.6
SLOW_REPLY_LATENCY_MS = 50.0
WATCHDOG = BY_NAME["bus_watchdog"].address
GOAL = BY_NAME["goal_position"].address


@pytest.fixture
def watched_robot(dxl_robot, bus_settings):
    return bus_settings(dxl_robot, {"bus_watchdog_ms": WATCHDOG_MS})


def watchdogs(chains):
    return {s.value("bus_watchdog") for c in chains.values() for s in c.servos.values()}


def test_arm_writes_the_configured_watchdog_to_every_servo(dxl_hal, chains):
    dxl_hal.connect()
    dxl_hal.arm()
    assert watchdogs(chains) == {1000 // 20}


@pytest.mark.parametrize("disarm", ["torque_off", "damp"])
def test_disarming_clears_the_watchdog(dxl_hal, chains, disarm):
    dxl_hal.connect()
    dxl_hal.arm()
    getattr(dxl_hal, disarm)()
    for c in chains.values():
        c.settle()
    assert watchdogs(chains) == {0}


def test_emulated_servo_holds_its_present_position_after_the_host_stops_talking(watched_robot):
    plant = MujocoPlant(World(watched_robot))
    plant.joints.model.opt.gravity[:] = 0.0
    chains = robot_chains(watched_robot, plant)
    for c in chains.values():
        c.start()
    hal = DynamixelHal(watched_robot, ports={n: c.port for n, c in chains.items()})
    k = watched_robot.joint_names.index("right_elbow")
    j = watched_robot.joint("right_elbow")
    servo = chains[j.bus].servos[j.id]
    try:
        hal.connect()
        hal.arm()
        targets = hal.last_targets_rad.copy()
        targets[k] = hal.upper_rad[k]
        hal.write(targets)
        chains[j.bus].settle()
        plant.step(20)
        time.sleep(QUIET_S)
        stopped_at = servo.value("present_position")
        held_rad = plant.joints.data.ctrl[plant.joints.index.actuator_ids[k]]
        assert (servo.value("bus_watchdog"), servo.value("goal_position")) == (-1, stopped_at)
        assert held_rad == pytest.approx(servo.link.tick_map.joint_rad(stopped_at), abs=1e-12)
        assert abs(held_rad - targets[k]) > 0.1
    finally:
        hal.close()
        for c in chains.values():
            c.stop()


@pytest.fixture
def quiet_too_long(watched_robot, chains):
    """A HAL on the plant-less chains, armed with a 300 ms watchdog, then silent for QUIET_S."""
    hal = DynamixelHal(watched_robot, ports={n: c.port for n, c in chains.items()})
    hal.connect()
    hal.arm()
    time.sleep(QUIET_S)
    yield hal
    hal.close()


def test_writing_after_a_gap_the_watchdog_punished_faults_instead_of_talking_on(quiet_too_long):
    with pytest.raises(HalFault) as info:
        quiet_too_long.write(quiet_too_long.last_targets_rad)
    assert re.fullmatch(r"bus 'upper': no instruction for \d+ ms, bus watchdog 300 ms: "
                        r"the servos stopped and hold; reconnect and arm to resume", str(info.value))


def test_arming_again_after_a_watchdog_stop_clears_it_and_watches_again(quiet_too_long, chains):
    with pytest.raises(HalFault):
        quiet_too_long.read()
    quiet_too_long.close()
    quiet_too_long.connect()
    quiet_too_long.arm()
    assert watchdogs(chains) == {WATCHDOG_MS // 20}


@pytest.fixture
def servo_port():
    servo = EmulatedServo(1, MODEL_NUMBERS["XM430-W350"])
    chain = DynamixelChain([servo]).start()
    port = LowLatencyPortHandler(chain.port, SLOW_REPLY_LATENCY_MS)
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = PacketHandler(2.0)
    ph.write1ByteTxRx(port, 1, BY_NAME["torque_enable"].address, 1)
    ph.write1ByteTxRx(port, 1, WATCHDOG, 1)
    time.sleep(0.1)
    yield servo, port, ph
    port.closePort()
    chain.stop()


def test_a_stopped_servo_reads_minus_one_and_refuses_goals(servo_port):
    servo, port, ph = servo_port
    assert ph.read1ByteTxRx(port, 1, WATCHDOG) == (0xFF, COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, 3000) == (COMM_SUCCESS, w.ERR_DATA_RANGE)


def test_writing_zero_clears_the_watchdog_stop_and_goals_apply_again(servo_port):
    servo, port, ph = servo_port
    assert ph.write1ByteTxRx(port, 1, WATCHDOG, 0) == (COMM_SUCCESS, 0)
    assert ph.write4ByteTxRx(port, 1, GOAL, 3000) == (COMM_SUCCESS, 0)
    assert servo.value("goal_position") == 3000


def test_watchdog_values_above_127_are_a_data_range_error(servo_port):
    servo, port, ph = servo_port
    ph.write1ByteTxRx(port, 1, WATCHDOG, 0)
    assert ph.write1ByteTxRx(port, 1, WATCHDOG, 128) == (COMM_SUCCESS, w.ERR_DATA_RANGE)


def test_watchdog_time_that_is_not_a_multiple_of_20_ms_is_refused(dxl_robot, bus_settings):
    robot = bus_settings(dxl_robot, {"bus_watchdog_ms": 310})
    with pytest.raises(ConfigError) as info:
        dynamixel_buses(robot)
    assert (info.value.field, info.value.problem) == (
        "buses.upper.bus_watchdog_ms", "must be 0 (off) or a multiple of 20 in [300.0, 2540] (3 control periods at least), got 310")


def test_watchdog_shorter_than_three_control_periods_is_refused(dxl_robot, bus_settings):
    robot = bus_settings(dxl_robot, {"bus_watchdog_ms": 200})
    with pytest.raises(ConfigError) as info:
        dynamixel_buses(robot)
    assert info.value.field == "buses.upper.bus_watchdog_ms"
