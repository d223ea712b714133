"""The example hardware configs: valid, generated from humanoid.toml, and checked by the HAL."""

import dataclasses
import tomllib

import pytest

from insactor.errors import ConfigError
from insactor.hal.can.config import can_buses
from insactor.hal.dynamixel.config import dynamixel_buses
from insactor.hal.can.profiles import PROFILES
from insactor.hal.hardware_configs import _HEADER, CAN_REDUCTION, CAN_WHAT, DYNAMIXEL_WHAT, can_config, dynamixel_config, to_toml
from insactor.robot import builtin_robot_path, load_robot

SIM = load_robot(builtin_robot_path("humanoid"))
SIM_FIELDS = ("name", "body", "axis", "range_rad", "kp", "kd", "max_velocity_rad_s", "max_torque_nm", "armature")


@pytest.mark.parametrize("name, fields", [
    ("humanoid_dynamixel", SIM_FIELDS),
    ("humanoid_can", tuple(f for f in SIM_FIELDS if f != "max_torque_nm")),
])
def test_hardware_config_has_the_sims_joints_axes_and_ranges(name, fields):
    hw = load_robot(builtin_robot_path(name))
    assert [tuple(getattr(j, f) for f in fields) for j in hw.joints] == [
        tuple(getattr(j, f) for f in fields) for j in SIM.joints]


def test_can_config_caps_each_joint_torque_at_what_its_motor_gives_through_the_reduction():
    hw = load_robot(builtin_robot_path("humanoid_can"))
    assert [j.max_torque_nm for j in hw.joints] == [
        min(s.max_torque_nm, CAN_REDUCTION * PROFILES[j.hardware["model"]].ranges.t_nm[1]) for j, s in zip(hw.joints, SIM.joints)]


@pytest.mark.parametrize("name, build, what", [
    ("humanoid_dynamixel", dynamixel_config, DYNAMIXEL_WHAT),
    ("humanoid_can", can_config, CAN_WHAT),
])
def test_hardware_config_file_is_what_the_generator_writes_now(name, build, what):
    sim = tomllib.loads(builtin_robot_path("humanoid").read_text())
    assert builtin_robot_path(name).read_text() == to_toml(build(sim), _HEADER.format(what=what))


def test_dynamixel_config_puts_28_joints_on_two_buses():
    buses = dynamixel_buses(load_robot(builtin_robot_path("humanoid_dynamixel")))
    assert [(b.settings.name, len(b.joints)) for b in buses] == [("upper", 14), ("lower", 14)]


def test_can_config_puts_28_motors_on_two_buses():
    buses = can_buses(load_robot(builtin_robot_path("humanoid_can")))
    assert [(b.settings.name, b.settings.channel, len(b.motors)) for b in buses] == [
        ("can_upper", "can0", 14), ("can_lower", "can1", 14)]


def with_bus_setting(robot, bus, **settings):
    b = robot.buses[bus]
    return dataclasses.replace(robot, buses={**robot.buses, bus: dataclasses.replace(b, settings={**b.settings, **settings})})


def with_hardware(robot, joint, **hardware):
    k = robot.joint_names.index(joint)
    joints = list(robot.joints)
    joints[k] = dataclasses.replace(joints[k], hardware={**joints[k].hardware, **hardware})
    return dataclasses.replace(robot, joints=tuple(joints))


def test_unknown_dynamixel_baudrate_names_the_field():
    robot = with_bus_setting(load_robot(builtin_robot_path("humanoid_dynamixel")), "upper", baudrate=12345)
    with pytest.raises(ConfigError) as info:
        dynamixel_buses(robot)
    assert info.value.field == "buses.upper.baudrate"


def test_unknown_servo_model_names_the_joint_field():
    robot = with_hardware(load_robot(builtin_robot_path("humanoid_dynamixel")), "neck_yaw", model="XX999")
    with pytest.raises(ConfigError) as info:
        dynamixel_buses(robot)
    k = robot.joint_names.index("neck_yaw")
    assert (info.value.field, info.value.problem.endswith("got 'XX999'")) == (f"joints[{k}].hardware.model", True)


@pytest.mark.parametrize("supply_v", [9.0, 16.5, "11.1", True])
def test_a_supply_voltage_outside_the_servos_voltage_limits_is_one_config_error(supply_v):
    robot = with_bus_setting(load_robot(builtin_robot_path("op3_dynamixel")), "main", supply_voltage_v=supply_v)
    with pytest.raises(ConfigError) as info:
        dynamixel_buses(robot)
    assert str(info.value) == (f"{robot.path}: buses.main.supply_voltage_v: must be a number in [9.5, 16] V "
                               f"(the servos' default voltage limits), got {supply_v!r}")


def test_the_supply_voltage_defaults_to_robotis_recommended_12_v():
    assert {b.settings.supply_voltage_v for b in dynamixel_buses(load_robot(builtin_robot_path("humanoid_dynamixel")))} == {12.0}


def test_retry_budget_of_a_whole_period_is_refused():
    robot = with_bus_setting(load_robot(builtin_robot_path("humanoid_dynamixel")), "lower", retry_budget_ms=40.0)
    with pytest.raises(ConfigError) as info:
        dynamixel_buses(robot)
    assert info.value.field == "buses.lower.retry_budget_ms"


def test_joint_range_beyond_the_motor_position_range_is_refused():
    robot = load_robot(builtin_robot_path("humanoid_can"))
    k = robot.joint_names.index("right_knee")
    joints = list(robot.joints)
    joints[k] = dataclasses.replace(joints[k], offset_rad=10.0)
    robot = dataclasses.replace(robot, joints=tuple(joints))
    with pytest.raises(ConfigError) as info:
        can_buses(robot)
    assert info.value.field == f"joints[{robot.joint_names.index('right_knee')}].range_rad"


def test_kd_beyond_the_motor_kd_range_is_refused():
    robot = with_hardware(load_robot(builtin_robot_path("humanoid_can")), "chest_pitch", reduction=1.0)
    with pytest.raises(ConfigError) as info:
        can_buses(robot)
    k = robot.joint_names.index("chest_pitch")
    assert str(info.value).endswith(f"joints[{k}].kd: 20.0 outside what the AK10-9 can give: motor kd range [0.0, 5.0]")


def test_unknown_can_interface_names_the_field():
    robot = with_bus_setting(load_robot(builtin_robot_path("humanoid_can")), "can_upper", interface="pcan")
    with pytest.raises(ConfigError) as info:
        can_buses(robot)
    assert info.value.field == "buses.can_upper.interface"


def test_stale_age_of_zero_is_refused_naming_the_field():
    robot = with_bus_setting(load_robot(builtin_robot_path("humanoid_can")), "can_lower", stale_after_ms=0)
    with pytest.raises(ConfigError) as info:
        can_buses(robot)
    assert str(info.value).endswith("buses.can_lower.stale_after_ms: must be a number > 0, got 0")
