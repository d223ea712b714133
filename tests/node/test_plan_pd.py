"""The open-loop PD baseline in the skill model's place: the plan's hinge angles, rate-limited."""

import numpy as np

from insactor.controller.skill_features import FeatureSizes
from insactor.node.plan_pd import PlanPdBaseline
from insactor.robot import builtin_robot_path, load_robot
from insactor.sim.model import robot_layout


def test_its_targets_are_the_planned_frames_hinge_angles_whatever_the_measured_state():
    op3 = load_robot(builtin_robot_path("op3"))
    sizes = FeatureSizes.of(robot_layout(op3))
    target = np.arange(sizes.target, dtype=float)[None]
    baseline = PlanPdBaseline(op3)
    for current in (np.zeros((1, sizes.current)), np.ones((1, sizes.current))):
        np.testing.assert_array_equal(baseline.act(current, target), target[:, -len(op3.joints):])


def test_its_targets_move_at_most_the_robots_step_a_tick():
    op3 = load_robot(builtin_robot_path("op3"))
    step = np.asarray(op3.max_target_step_rad)
    moved = PlanPdBaseline(op3).limit(np.full(len(op3.joints), 5.0), np.zeros(len(op3.joints)))
    assert np.all(moved <= step) and np.all(moved > 0.99 * step)
