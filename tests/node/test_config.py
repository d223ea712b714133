"""NodeConfig refuses settings that cannot work, naming the field and the value."""

import pytest

from insactor.errors import UserError
from insactor.node.config import NodeConfig
from insactor.robot import builtin_robot_path, load_robot


@pytest.mark.parametrize("settings, message", [
    ({"arrive_m": 0.0}, "arrive_m must be positive, got 0.0"),
    ({"planned_posture_window_s": -0.1}, "planned_posture_window_s must be >= 0, got -0.1"),
    ({"goal_replan_s": 0.1}, "goal_replan_s must be longer than plan_budget_s (0.2 s), got 0.1"),
    ({"history_frames": 0}, "history_frames must be >= 1, got 0"),
    ({"spin_ms": -1.0}, "--spin-ms must be >= 0, got -1"),
])
def test_a_setting_that_cannot_work_is_refused_with_its_name_and_value(settings, message):
    with pytest.raises(UserError) as exc:
        NodeConfig(**settings)
    assert str(exc.value) == message


def test_arriving_and_the_planned_posture_can_be_switched_off():
    config = NodeConfig(arrive_m=None, planned_posture_window_s=None)
    assert (config.arrive_m, config.planned_posture_window_s) == (None, None)


def test_a_spin_of_more_than_half_the_inner_period_is_refused():
    with pytest.raises(UserError) as exc:
        NodeConfig(inner_hz=480.0, spin_ms=2.0).check_spin(load_robot())
    assert str(exc.value) == "--spin-ms 2 is more than half the loop period (2.08 ms at 480 Hz)"


def test_the_same_spin_is_accepted_under_the_skill_rate_alone():
    config = NodeConfig(spin_ms=2.0)
    config.check_spin(load_robot())
    assert (config.write_hz(load_robot()), config.inner_ratio(load_robot())) == (30.0, 1)


def test_the_op3_writes_its_targets_at_robotis_8_ms_cycle_two_writes_a_skill_tick():
    op3 = load_robot(builtin_robot_path("op3"))
    assert (NodeConfig().write_hz(op3), NodeConfig().inner_ratio(op3), NodeConfig(inner_hz=62.5).inner_ratio(op3)) == (125.0, 2, 1)
