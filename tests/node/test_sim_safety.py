"""`insactor sim` runs the node through the MuJoCo HAL and the robot config's safety layer: what the
layer does to the controller's targets reaches the actuators and is counted in the run's JSON."""

import json

import numpy as np

from insactor.cli import main

from .test_node import FAST

NECK_YAW_UPPER_RAD = 1.55
"""configs/robots/humanoid.toml: neck_yaw range [-1.6, 1.55] rad, max_velocity_rad_s 10 (0.333 rad a tick)."""


class Overreaching:
    """The committed skill controller with neck_yaw's target put 1 rad past its upper limit every tick."""

    def __init__(self, skill, joint: int):
        self.skill = skill
        self.joint = joint

    def limit(self, raw_rad, last_rad):
        targets = self.skill.limit(raw_rad, last_rad).copy()
        targets[self.joint] = NECK_YAW_UPPER_RAD + 1.0
        return targets

    def __getattr__(self, name):
        return getattr(self.skill, name)


def test_a_target_beyond_a_joint_limit_is_clipped_before_the_actuator_and_counted(make_node, robot, skill):
    k = robot.joint_names.index("neck_yaw")
    node, world = make_node(skill_model=Overreaching(skill, k), **FAST)
    actuator = world.joints.index.actuator_ids[k]
    ctrl_rad = []
    node.on_tick = lambda: ctrl_rad.append(float(world.data.ctrl[actuator])) is None
    node.run(1.0)
    safety = node.backend.safety.summary()
    assert (safety["hal"], safety["safety"]["writes"]) == ("mujoco", 30)
    assert (safety["safety"]["targets_clipped"], safety["safety"]["writes_clipped"]) == (30, 30)
    assert max(ctrl_rad) == ctrl_rad[-1] == NECK_YAW_UPPER_RAD
    assert np.all(np.diff(ctrl_rad) <= robot.max_target_step_rad[k] + 1e-12)


def test_the_sim_json_names_the_mujoco_hal_and_the_safety_layer_it_went_through(capsys):
    assert main(["sim", "a person walks forward", "--seconds", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    counters = {key: out["safety"][key] for key in ("writes", "targets_nonfinite", "watchdog_holds", "faults", "state", "reason")}
    assert out["hal"] == "mujoco"
    assert counters == {"writes": 15, "targets_nonfinite": 0, "watchdog_holds": 0, "faults": 0, "state": "closed",
                        "reason": "node finished"}


def test_a_clip_run_in_sim_goes_through_the_same_safety_layer(capsys):
    assert main(["sim", "--clip", "humanoid3d_walk", "--seconds", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (out["hal"], out["safety"]["writes"], out["safety"]["state"]) == ("mujoco", 15, "closed")
