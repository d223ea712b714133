"""CAN config checks against the motor profiles: each refusal is one line naming file, field and value."""

import dataclasses
import subprocess
import sys

import pytest

from insactor.errors import ConfigError
from insactor.hal.can.config import can_buses
from insactor.robot import builtin_robot_path, load_robot

ROBOT = load_robot(builtin_robot_path("humanoid_can"))
PATH = str(ROBOT.path)


def _joint(name, hardware=None, **fields):
    """The example robot with joint `name` changed: `fields` replaced, `hardware` keys added."""
    k = ROBOT.joint_names.index(name)
    j = ROBOT.joints[k]
    joints = list(ROBOT.joints)
    joints[k] = dataclasses.replace(j, hardware={**j.hardware, **(hardware or {})}, **fields)
    return dataclasses.replace(ROBOT, joints=tuple(joints))


def _bus(name, **settings):
    b = ROBOT.buses[name]
    return dataclasses.replace(ROBOT, buses={**ROBOT.buses, name: dataclasses.replace(b, settings={**b.settings, **settings})})


def _refusal(robot) -> str:
    with pytest.raises(ConfigError) as info:
        can_buses(robot)
    return str(info.value)


def _k(name):
    return ROBOT.joint_names.index(name)


@pytest.mark.parametrize("robot, line", [
    (_joint("right_hip_pitch", kp=2004.0),
     f"joints[{_k('right_hip_pitch')}].kp: 2004.0 outside what the AK10-9 can give through reduction 2: "
     "motor kp range [0.0, 500.0]"),
    (_joint("right_hip_pitch", hardware={"reduction": 1.0}),
     f"joints[{_k('right_hip_pitch')}].kd: 20.0 outside what the AK10-9 can give: motor kd range [0.0, 5.0]"),
    (_joint("left_knee", max_torque_nm=131.0),
     f"joints[{_k('left_knee')}].max_torque_nm: 131.0 outside what the AK10-9 can do through reduction 2: "
     "motor range [-65.0, 65.0] N m"),
    (_joint("left_knee", max_velocity_rad_s=26.0),
     f"joints[{_k('left_knee')}].max_velocity_rad_s: 26.0 outside what the AK10-9 can do through reduction 2: "
     "motor range [-50.0, 50.0] rad/s"),
], ids=["kp", "kd", "torque", "velocity"])
def test_a_limit_beyond_what_the_model_can_do_is_refused_in_one_line(robot, line):
    assert _refusal(robot) == f"{PATH}: {line}"


def test_a_can_id_equal_to_the_master_id_is_refused():
    assert _refusal(_joint("right_knee", id=0)) == (
        f"{PATH}: joints[{_k('right_knee')}].id: 0 is the bus's master_id (buses.can_lower.master_id)")


def test_a_master_id_equal_to_a_motor_id_is_refused():
    assert _refusal(_bus("can_upper", master_id=1)) == f"{PATH}: joints[0].id: 1 is the bus's master_id (buses.can_upper.master_id)"


def test_a_can_id_beyond_the_katz_firmwares_range_is_refused():
    robot = _joint("left_elbow", id=128, hardware={"model": "katz-motorcontrol"})
    assert _refusal(robot) == f"{PATH}: joints[{_k('left_elbow')}].id: 128 outside the katz-motorcontrol's CAN id range 0..127"


def test_a_damiao_id_its_reply_cannot_carry_is_refused():
    assert _refusal(_joint("neck_yaw", id=17)) == f"{PATH}: joints[{_k('neck_yaw')}].id: 17 outside the DM-J4310's CAN id range 0..15"


def test_a_range_override_beyond_the_models_is_refused():
    robot = _joint("neck_yaw", hardware={"t_range_nm": [-12.0, 12.0]})
    assert _refusal(robot) == (f"{PATH}: joints[{_k('neck_yaw')}].hardware.t_range_nm: [-12.0, 12.0] goes beyond "
                               "the DM-J4310's range [-10.0, 10.0]")


def test_a_range_override_of_a_fixed_range_is_refused():
    robot = _joint("left_knee", hardware={"kd_range": [0.0, 50.0]})
    assert _refusal(robot) == (f"{PATH}: joints[{_k('left_knee')}].hardware.kd_range: [0.0, 50.0] differs from "
                               "the AK10-9's fixed range [0.0, 5.0]")


def test_gains_beyond_a_katz_motors_flashed_kd_max_are_refused():
    robot = _joint("left_elbow", hardware={"model": "katz-motorcontrol", "kd_range": [0.0, 1.0]})
    assert _refusal(robot) == (f"{PATH}: joints[{_k('left_elbow')}].kd: 7.0 outside what the katz-motorcontrol can give "
                               "through reduction 2: motor kd range [0.0, 1.0]")


def test_a_flashed_range_within_the_models_is_used_for_the_codec():
    robot = _joint("neck_yaw", hardware={"p_range_rad": [-3.2, 3.2]})
    m = next(m for b in can_buses(robot) for m in b.motors if m.name == "neck_yaw")
    assert m.ranges.p_rad == (-3.2, 3.2)


def test_a_reply_id_rule_the_model_does_not_use_is_refused():
    robot = _joint("neck_yaw", hardware={"reply_id": "motor"})
    assert _refusal(robot) == f"{PATH}: joints[{_k('neck_yaw')}].hardware.reply_id: the DM-J4310 replies on 'master', got 'motor'"


def test_a_cubemars_motor_answering_on_the_master_id_replies_there():
    m = next(m for b in can_buses(_joint("right_knee", hardware={"reply_id": "master"})) for m in b.motors
             if m.name == "right_knee")
    assert m.reply_arbitration_id == 0


def test_two_reply_formats_on_one_reply_id_are_refused():
    robot = _joint("left_elbow", hardware={"reply_id": "master"})
    assert _refusal(robot) == (f"{PATH}: joints[{_k('left_elbow')}].hardware.model: AK80-9 replies on id 16 in another "
                               "format than the DM-J4310 of joint 'neck_pitch': give them different reply ids or buses")


def test_an_unknown_model_is_refused_naming_the_models():
    assert _refusal(_joint("left_knee", hardware={"model": "mit-large"})) == (
        f"{PATH}: joints[{_k('left_knee')}].hardware.model: must be one of AK10-9, AK60-6, AK70-10, AK80-9, DM-J4310, "
        "katz-motorcontrol, got 'mit-large'")


def test_deploy_on_a_refused_config_exits_2_with_one_line(tmp_path):
    text = builtin_robot_path("humanoid_can").read_text().replace("max_torque_nm = 130.0", "max_torque_nm = 400.0", 1)
    text = text.replace('mjcf = "humanoid.xml"', f'mjcf = "{builtin_robot_path("humanoid").parent / "humanoid.xml"}"')
    config = tmp_path / "bad_can.toml"
    config.write_text(text)
    run = subprocess.run([sys.executable, "-m", "insactor.cli", "deploy", "--robot", str(config), "--emulate", "--arm",
                          "walk forward", "--seconds", "1", "--json"], capture_output=True, text=True, timeout=120)
    assert (run.returncode, run.stdout, run.stderr) == (2, "", (
        f"insactor: error: {config}: joints[0].max_torque_nm: 400.0 outside what the AK10-9 can do through reduction 2: "
        "motor range [-65.0, 65.0] N m\n"))
