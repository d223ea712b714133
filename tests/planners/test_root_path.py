"""The root path rebuilt from the plan's own velocity."""

import numpy as np
import pytest

from insactor.planners import motion
from insactor.planners.root_path import root_from_velocity
from insactor.planners.synthetic import posed_clip

L = motion.humanoid_layout()


def test_a_dragged_root_is_put_back_on_the_path_its_velocity_walks():
    walk = posed_clip("turn", 60, 1.0, 0.5, 0.3).states
    dragged = walk.copy()
    dragged[10:, 1] += 1.5
    rebuilt = root_from_velocity(dragged, L, 30.0, start=0, goal_xy=None)
    assert np.abs(rebuilt[:, :2] - walk[:, :2]).max() < 0.02


def test_frames_before_the_start_keep_their_root():
    walk = posed_clip("walk", 60, 1.0, 0.0, 0.3).states
    shifted = walk.copy()
    shifted[:5, :2] += 0.3
    rebuilt = root_from_velocity(shifted, L, 30.0, start=4, goal_xy=None)
    assert np.array_equal(rebuilt[:5], shifted[:5])


def test_with_a_goal_the_path_ends_on_it():
    walk = posed_clip("walk", 60, 1.0, 0.0, 0.3).states
    rebuilt = root_from_velocity(walk, L, 30.0, start=0, goal_xy=np.array([1.0, 2.0]))
    assert rebuilt[-1, :2] == pytest.approx([1.0, 2.0], abs=1e-12)
    assert np.abs(rebuilt[0, :2]).max() < 1e-12
