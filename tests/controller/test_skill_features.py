"""The skill features: numpy at run time and torch in training compute the same numbers."""

import numpy as np
import pytest

from insactor.controller.reference import TargetParts, extend_loop, reference_from_clip
from insactor.controller.skill_features import FeatureSizes, body_pos_heading, current_features, qstate
from insactor.datasets.deepmimic import import_clip
from insactor.robot import load_robot
from insactor.sim.rotations import heading_angle
from insactor.sim.world import World

torch = pytest.importorskip("torch")
from insactor.controller.training.torch_kinematics import (  # noqa: E402
    HumanoidFK,
    heading_frame_bodies,
    quat_to_mat,
    target_features,
)


@pytest.fixture(scope="module")
def walk_world():
    robot = load_robot()
    world = World(robot)
    clip = import_clip("humanoid3d_walk", robot)
    ref = reference_from_clip(clip, robot, model=world.model)
    world.reset_to_qpos(ref.qpos[5], ref.qvel[5])
    for _ in range(3):
        world.step(ref.qpos[6, 7:35])
    return world, ref


def test_the_humanoids_feature_sizes_follow_its_28_hinges_and_13_bodies(walk_world):
    world, _ = walk_world
    sizes = FeatureSizes.of(world.layout)
    assert (sizes.n_hinges, sizes.n_bodies, sizes.qstate, sizes.current, sizes.target) == (28, 13, 67, 106, 151)
    assert (sizes.qstate_hinges, sizes.qstate_hinge_rates) == (slice(11, 39), slice(39, 67))
    q, v = world.robot_coordinates()
    assert current_features(q, v, body_pos_heading(world)).shape == (sizes.current,)


def test_torch_kinematics_matches_mujoco_body_positions(walk_world):
    world, _ = walk_world
    fk = HumanoidFK(world.model, world.index)
    q = torch.tensor(qstate(world.data.qpos[:35], world.data.qvel[:34])[None], dtype=torch.float32)
    pos, _ = heading_frame_bodies(fk, q)
    np.testing.assert_allclose(pos[0].numpy(), body_pos_heading(world), atol=1e-5)


def test_torch_target_features_match_numpy(walk_world):
    world, ref = walk_world
    parts = TargetParts.of(ref, world.layout)
    xy, yaw = world.data.qpos[:2].copy(), heading_angle(world.data.qpos[3:7])
    expected = parts.features(20, xy, yaw)
    t = lambda a: torch.tensor(np.asarray(a)[None], dtype=torch.float32)  # noqa: E731
    got = target_features(t(xy), t(yaw), t(parts.xy[20]), t(parts.yaw[20]), t(parts.body_pos[20]),
                          quat_to_mat(t(parts.body_quat[20])), t(parts.root_linvel[20]), t(parts.root_angvel[20]),
                          t(parts.hinges[20]))
    np.testing.assert_allclose(got[0].numpy(), expected, atol=1e-5)


def test_target_seen_from_itself_has_zero_root_offset(walk_world):
    world, ref = walk_world
    parts = TargetParts.of(ref, world.layout)
    feats = parts.features(12, parts.xy[12], parts.yaw[12])
    np.testing.assert_allclose(feats[0:2], [0.0, 0.0], atol=1e-12)


def test_current_features_hold_hinge_angles_at_columns_11_to_39(walk_world):
    world, _ = walk_world
    cur = current_features(world.data.qpos[:35], world.data.qvel[:34], body_pos_heading(world))
    np.testing.assert_array_equal(cur[11:39], world.data.qpos[7:35])


def test_extended_loop_continues_without_a_jump():
    clip = import_clip("humanoid3d_walk")
    qpos, _ = extend_loop(clip, 10.0)
    assert len(qpos) >= 300
    steps = np.linalg.norm(np.diff(qpos[:, :2], axis=0), axis=1)
    assert steps.max() < 3 * np.median(steps)


def test_reference_from_states_recovers_the_joint_trajectory_of_consistent_states():
    from insactor.controller.reference import reference_from_states

    robot = load_robot()
    world = World(robot)
    clip_ref = reference_from_clip(import_clip("humanoid3d_punch", robot), robot, model=world.model)
    ref = reference_from_states("plan:punch", clip_ref.states, robot, model=world.model)
    np.testing.assert_allclose(ref.qpos, clip_ref.qpos, atol=1e-8)
    np.testing.assert_allclose(ref.world_body_pos, clip_ref.world_body_pos, atol=1e-8)


def test_a_leaning_reference_is_not_a_fall_but_lying_down_under_a_standing_one_is():
    from insactor.controller.reference import fell_off_reference

    robot = load_robot()
    world = World(robot)
    spin = reference_from_clip(import_clip("humanoid3d_spin", robot), robot, model=world.model)
    leaning = int(np.argmax([abs(q[4]) + abs(q[5]) for q in spin.qpos]))
    world.reset_to_qpos(spin.qpos[leaning], spin.qvel[leaning])
    assert not fell_off_reference(world, spin, leaning)
    lying = spin.qpos[0].copy()
    lying[2] = 0.15
    lying[3:7] = [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]
    world.reset_to_qpos(lying, np.zeros(34))
    assert fell_off_reference(world, spin, 0)
