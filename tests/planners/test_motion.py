"""State-sequence operations: canonicalisation, mirroring, looping, speed changes, chaining."""

import mujoco
import numpy as np
import pytest

from insactor.planners import motion
from insactor.planners.synthetic import posed_clip
from insactor.robot import load_robot
from insactor.sim.model import build_model, model_index
from insactor.sim.rotations import heading_angle
from insactor.sim.state import set_state, state_from_data

L = motion.humanoid_layout()


def airborne(states: np.ndarray) -> np.ndarray:
    """The sequence with every body 1 m higher, so that no foot is down."""
    out = states.copy()
    out[:, L.body_pos.start + 2 : L.body_pos.stop : 3] += 1.0
    return out


@pytest.fixture(scope="module")
def turn():
    return posed_clip("turn", 30, 1.0, 0.6, 0.5).states


def test_canonical_first_frame_is_at_origin_with_heading_zero(turn):
    c = motion.canonicalise(motion.move_on_floor(turn, L, 1.3, np.array([4.0, -2.0])), L)
    assert np.allclose(c[0, :2], 0.0, atol=1e-12)
    assert abs(float(heading_angle(c[0, L.root_quat]))) < 1e-12


def test_canonicalising_keeps_heading_frame_body_features(turn):
    c = motion.canonicalise(motion.move_on_floor(turn, L, 1.3, np.array([4.0, -2.0])), L)
    assert np.array_equal(c[:, L.body_pos.start :], turn[:, L.body_pos.start :])


def test_canonicalise_undoes_a_floor_move(turn):
    moved = motion.move_on_floor(turn, L, -2.0, np.array([1.0, 3.0]))
    assert np.allclose(motion.canonicalise(moved, L), motion.canonicalise(turn, L), atol=1e-9)


def test_mirror_twice_is_identity(turn):
    assert np.allclose(motion.mirror(motion.mirror(turn, L), L), turn, atol=1e-15)


def test_mirror_of_a_left_turn_turns_right(turn):
    yaw = heading_angle(motion.mirror(turn, L)[:, L.root_quat])
    assert yaw[-1] < -0.5 and heading_angle(turn[-1, L.root_quat]) > 0.5


def test_mirrored_state_is_a_reachable_pose_of_the_humanoid(turn):
    robot = load_robot()
    model = build_model(robot)
    index = model_index(model, robot)
    data = mujoco.MjData(model)
    mirrored = motion.mirror(turn[7], L)
    set_state(model, data, index, mirrored)
    assert np.allclose(state_from_data(model, data, index), mirrored, atol=1e-6)


def test_continuous_quats_never_flip_and_keep_rotations(turn):
    flipped = turn.copy()
    flipped[::2, L.body_quat] *= -1
    c = motion.continuous_quats(flipped, L)
    q = c[:, L.body_quat].reshape(len(c), -1, 4)
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) > 0)
    assert np.all(q[0, :, 0] >= 0)
    assert np.allclose(np.abs(np.sum(q * turn[:, L.body_quat].reshape(q.shape), axis=-1)), 1.0)


def test_loop_continues_each_cycle_from_the_last_frame():
    walk = airborne(posed_clip("walk", 20, 1.0, 0.0, 0.4).states)
    long = motion.loop_to_length(walk, L, 50)
    assert long.shape == (50, L.dim)
    assert np.allclose(long[20:, 0] - long[19:-1, 0], walk[1, 0] - walk[0, 0], atol=1e-9)


def test_loop_keeps_the_standing_foot_where_it_stands_across_the_seam():
    from insactor.planners.corpus import deepmimic_clips
    from insactor.planners.kinematics import lowest_corner_steps

    walk = deepmimic_clips()["humanoid3d_walk"].states
    now, nxt, down = lowest_corner_steps(motion.loop_to_length(walk, L, 2 * len(walk)), L)
    seam = len(walk) - 1
    assert down[seam].tolist() == [True, False]
    assert np.linalg.norm(nxt[seam, 0, :2] - now[seam, 0, :2]) < 1e-9


def test_standing_foot_shift_is_zero_when_no_foot_is_down(turn):
    lifted = airborne(turn[:2])
    assert motion.standing_foot_shift(lifted[0], lifted[1], L).tolist() == [0.0, 0.0]


def test_lift_onto_floor_raises_only_the_frames_whose_foot_goes_through(turn):
    from insactor.planners.kinematics import foot_corners

    sunk = turn[:8].copy()
    lowest = foot_corners(sunk, L)[..., 2].min(axis=(1, 2))
    sunk[5:7, L.body_pos.start + 2 : L.body_pos.stop : 3] -= (lowest[5:7] + 0.03)[:, None]
    sunk[5:7, 2] -= lowest[5:7] + 0.03
    lifted = motion.lift_onto_floor(sunk, L, start=6)
    assert np.array_equal(lifted[:6], sunk[:6]) and np.array_equal(lifted[7:], sunk[7:])
    assert foot_corners(lifted[6:7], L)[..., 2].min() == pytest.approx(0.0, abs=1e-12)
    assert lifted[6, 2] - sunk[6, 2] == pytest.approx(0.03, abs=1e-12)


def test_smooth_upper_envelope_is_no_lower_than_any_value_and_eases_a_spike():
    spike = np.zeros(21)
    spike[10] = 0.06
    envelope = motion.smooth_upper_envelope(spike, 4)
    assert np.all(envelope >= spike)
    assert envelope[10] == pytest.approx(0.06, abs=1e-15)
    assert np.max(np.abs(np.diff(envelope))) == pytest.approx(0.06 / 9, abs=1e-15)
    assert envelope[:2].tolist() == [0.0, 0.0] and envelope[-2:].tolist() == [0.0, 0.0]


def test_smooth_lift_keeps_the_history_and_every_foot_out_of_the_floor(turn):
    from insactor.planners.kinematics import foot_corners

    sunk = turn[:16].copy()
    lowest = foot_corners(sunk, L)[..., 2].min(axis=(1, 2))
    sunk[9, L.body_pos.start + 2 : L.body_pos.stop : 3] -= lowest[9] + 0.03
    sunk[9, 2] -= lowest[9] + 0.03
    lifted = motion.lift_onto_floor(sunk, L, start=6, smooth_half_width=3)
    assert np.array_equal(lifted[:6], sunk[:6])
    assert foot_corners(lifted[6:], L)[..., 2].min() >= -1e-12
    assert np.count_nonzero(lifted[6:, 2] - sunk[6:, 2]) > 1


def test_hold_pads_with_the_last_pose_at_rest(turn):
    held = motion.hold_to_length(turn, L, 40)
    assert np.array_equal(held[-1, : L.body_linvel.start], turn[-1, : L.body_linvel.start])
    assert not held[30:, L.body_linvel.start :].any()


def test_speed_change_shortens_and_scales_velocities():
    walk = posed_clip("walk", 21, 1.0, 0.0, 0.4).states
    fast = motion.change_speed(walk, L, 2.0)
    assert len(fast) == 11
    assert np.allclose(fast[5, L.body_linvel], 2.0 * walk[10, L.body_linvel])


def test_append_aligned_starts_where_the_first_ends(turn):
    flying = airborne(turn)
    joined = motion.append_aligned(flying, flying, L, blend_frames=0)
    assert len(joined) == 2 * len(turn) - 1
    assert np.allclose(joined[len(turn) - 1], flying[-1])
    step = joined[len(turn), :2] - joined[len(turn) - 1, :2]
    assert abs(float(np.linalg.norm(step)) - float(np.linalg.norm(turn[1, :2] - turn[0, :2]))) < 1e-9


def test_foot_corners_are_the_boxes_turned_by_the_foot_then_by_the_root_heading_and_moved_by_the_root_x_y(turn):
    from insactor.planners.kinematics import HUMANOID_FEET, foot_corners
    from insactor.sim.rotations import heading_angle, quat_normalize, quat_to_mat, rotate, yaw_quat

    states = turn[:10].copy()
    states[:, L.root_quat] *= 1.5
    parts = L.split(states)
    ids = [L.body_names.index(n) for n in HUMANOID_FEET.bodies]
    rot = quat_to_mat(quat_normalize(parts["body_quat"][:, ids]))
    local = parts["body_pos"][:, ids, None, :] + np.einsum("tfij,fcj->tfci", rot, HUMANOID_FEET.corners_m)
    yaw = np.broadcast_to(yaw_quat(heading_angle(quat_normalize(parts["root_quat"])))[:, None, None, :], local.shape[:-1] + (4,))
    expected = rotate(yaw, local)
    expected[..., :2] += parts["root_pos"][:, None, None, :2]
    assert np.allclose(foot_corners(states, L), expected, atol=1e-12)
