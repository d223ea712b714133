"""The root path rebuilt from the plan's own velocity or from its standing feet."""

import numpy as np
import pytest

from insactor.planners import motion
from insactor.planners.corpus import deepmimic_clips
from insactor.planners.kinematics import lowest_corner_steps, velocity_path_xy
from insactor.planners.root_path import FOOT_SLIP_LIMIT_M_S, heading_from_yaw_rate, root_from_feet, root_from_velocity, walk_to_goal
from insactor.planners.synthetic import posed_clip
from insactor.sim.rotations import heading_angle, quat_mul, yaw_quat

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


def _dragged_walk() -> tuple[np.ndarray, np.ndarray]:
    """The DeepMimic walk, and the same with its root dragged sideways 1 cm a frame (its feet skate)."""
    walk = deepmimic_clips()["humanoid3d_walk"].states
    dragged = walk.copy()
    dragged[:, 1] += 0.01 * np.arange(len(walk))
    return walk, dragged


def test_a_foot_standing_alone_stays_where_it_stands():
    _, dragged = _dragged_walk()
    rebuilt = root_from_feet(dragged, L, 30.0, start=0, goal_xy=None, slip_limit_m_s=np.inf)
    now, nxt, down = lowest_corner_steps(rebuilt, L)
    moved_m = np.linalg.norm((nxt - now)[..., :2], axis=-1)
    alone = down & (down.sum(axis=1, keepdims=True) == 1)
    assert alone.sum() > 20
    assert moved_m[alone].max() < 1e-9


def test_a_dragged_root_is_put_back_under_the_walking_feet():
    walk, dragged = _dragged_walk()
    rebuilt = root_from_feet(dragged, L, 30.0, start=0, goal_xy=None)
    assert np.abs(rebuilt[:, :2] - walk[:, :2]).max() < 0.05
    assert np.abs(dragged[:, :2] - walk[:, :2]).max() > 0.35


def test_a_root_step_from_the_feet_departs_from_the_velocity_step_by_at_most_the_slip_limit():
    _, dragged = _dragged_walk()
    rebuilt = root_from_feet(dragged, L, 30.0, start=0, goal_xy=None)
    departure_m = np.linalg.norm(np.diff(rebuilt[:, :2], axis=0) - np.diff(velocity_path_xy(dragged, L, 30.0), axis=0), axis=-1)
    assert departure_m.max() <= FOOT_SLIP_LIMIT_M_S / 30.0 + 1e-12
    assert departure_m.max() > 0.5 * FOOT_SLIP_LIMIT_M_S / 30.0


def test_the_path_from_the_feet_keeps_the_frames_before_the_start_and_ends_on_the_goal():
    _, dragged = _dragged_walk()
    rebuilt = root_from_feet(dragged, L, 30.0, start=4, goal_xy=np.array([1.0, 2.0]))
    assert np.array_equal(rebuilt[:5], dragged[:5])
    assert rebuilt[-1, :2] == pytest.approx([1.0, 2.0], abs=1e-12)


def _extra_steps_to(goal_offset_xy: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Per frame pair of the dragged walk, how far the root path from the feet moves beyond its path
    without a goal to end `goal_offset_xy` past that path's end, and whether no foot is down there."""
    _, dragged = _dragged_walk()
    free = root_from_feet(dragged, L, 30.0, start=0, goal_xy=None)
    to_goal = root_from_feet(dragged, L, 30.0, start=0, goal_xy=free[-1, :2] + np.array(goal_offset_xy))
    extra_m = np.linalg.norm(np.diff(to_goal[:, :2] - free[:, :2], axis=0), axis=-1)
    return extra_m, ~lowest_corner_steps(dragged, L)[2].any(axis=1)


def test_a_short_way_left_to_a_goal_is_made_up_where_no_foot_is_down():
    extra_m, unsupported = _extra_steps_to((0.03, -0.04))
    assert unsupported.sum() == 2
    assert extra_m[~unsupported].max() < 1e-12
    assert extra_m[unsupported].tolist() == pytest.approx([0.025, 0.025], abs=1e-12)


def test_a_long_way_left_to_a_goal_takes_the_slip_limit_where_no_foot_is_down_and_spreads_the_rest():
    extra_m, unsupported = _extra_steps_to((0.3, -0.4))
    even_m = (0.5 - 2 * FOOT_SLIP_LIMIT_M_S / 30.0) / len(extra_m)
    assert extra_m[~unsupported] == pytest.approx(np.full((~unsupported).sum(), even_m), abs=1e-12)
    assert extra_m[unsupported] == pytest.approx(np.full(2, FOOT_SLIP_LIMIT_M_S / 30.0 + even_m), abs=1e-12)


def _headings(states: np.ndarray) -> np.ndarray:
    return np.unwrap(heading_angle(states[:, L.root_quat]))


def test_a_jumping_heading_is_rebuilt_from_the_yaw_rate():
    turn = posed_clip("turn", 60, 1.0, 0.5, 0.3).states
    jumping = turn.copy()
    jumps = np.where(np.arange(60) % 8 < 4, 0.0, 1.5)
    jumping[:, L.root_quat] = quat_mul(yaw_quat(jumps), turn[:, L.root_quat])
    rebuilt = heading_from_yaw_rate(jumping, L, 30.0, start=0)
    assert np.abs(_headings(rebuilt) - _headings(turn)).max() < 1e-3


def test_the_rebuilt_heading_keeps_the_root_tilt():
    turn = posed_clip("turn", 60, 1.0, 0.5, 0.3).states
    rebuilt = heading_from_yaw_rate(turn, L, 30.0, start=0)
    assert np.abs(np.abs(np.sum(rebuilt[:, L.root_quat] * turn[:, L.root_quat], axis=-1)) - 1.0).max() < 1e-6


def test_frames_up_to_the_start_keep_their_heading():
    turn = posed_clip("turn", 60, 1.0, 0.5, 0.3).states
    turned = turn.copy()
    turned[:, L.root_quat] = quat_mul(yaw_quat(np.full(60, 0.7)), turn[:, L.root_quat])
    rebuilt = heading_from_yaw_rate(turned, L, 30.0, start=10)
    assert np.array_equal(rebuilt[:11], turned[:11])
    assert _headings(rebuilt)[-1] - _headings(turned)[-1] == pytest.approx(0.0, abs=1e-3)


def test_walking_to_the_goal_ends_the_roots_own_velocity_path_on_it():
    walk = posed_clip("walk", 60, 1.0, 0.0, 0.3).states
    walked = walk_to_goal(walk, L, 30.0, start=0, goal_xy=np.array([1.0, 2.0]))
    assert velocity_path_xy(walked, L, 30.0)[-1] == pytest.approx([1.0, 2.0], abs=1e-9)


def test_walking_to_the_goal_moves_every_body_alike_and_changes_nothing_else():
    turn = posed_clip("turn", 60, 1.0, 0.5, 0.3).states
    walked = walk_to_goal(turn, L, 30.0, start=5, goal_xy=np.array([-1.0, 2.0]))
    assert np.array_equal(walked[:6], turn[:6])
    others = np.ones(turn.shape[1], dtype=bool)
    others[L.body_linvel] = False
    assert np.array_equal(walked[:, others], turn[:, others])
    shift = (walked - turn)[:, L.body_linvel].reshape(60, L.n_bodies, 3)
    assert np.abs(shift - shift[:, :1]).max() < 1e-12
    assert np.abs(shift[..., 2]).max() == 0.0


def test_the_velocity_path_does_not_depend_on_the_length_of_the_root_quaternion():
    turn = posed_clip("turn", 60, 1.0, 0.5, 0.3).states
    shrunk = turn.copy()
    shrunk[:, L.root_quat] *= 0.5
    np.testing.assert_allclose(velocity_path_xy(shrunk, L, 30.0), velocity_path_xy(turn, L, 30.0), atol=1e-12)
