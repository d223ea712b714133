"""The skill features: the numbers the committed skill models were run on, and torch in training
computes the same ones."""

import json
from pathlib import Path

import numpy as np
import pytest

from insactor.controller.reference import TargetParts, extend_loop, reference_from_clip
from insactor.controller.skill_features import FeatureSizes, PlanTargets, body_pos_heading, current_features, qstate, world_features
from insactor.datasets.deepmimic import import_clip
from insactor.robot import load_robot
from insactor.sim.rotations import heading_angle, quat_mul, quat_normalize, quat_to_mat, rotate, yaw_quat
from insactor.sim.world import World

PINNED = json.loads((Path(__file__).parent / "skill_features_pinned.json").read_text())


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
    world, ref = walk_world
    sizes = FeatureSizes.of(world.layout)
    assert (sizes.n_hinges, sizes.n_bodies, sizes.qstate, sizes.current, sizes.target) == (28, 13, 67, 106, 151)
    assert (sizes.qstate_hinges, sizes.qstate_hinge_rates) == (slice(11, 39), slice(39, 67))
    assert world_features(world).shape == (sizes.current,)
    assert PlanTargets(TargetParts.of(ref, world.layout)).features(3, world.data.qpos[:2], 0.0).shape == (sizes.target,)


def _pinned_targets() -> PlanTargets:
    return PlanTargets(TargetParts(**{k: np.asarray(v, dtype=float) for k, v in PINNED["frame"].items()}))


def test_the_features_of_a_pinned_state_and_frame_are_the_committed_models_inputs():
    """The network sees float32: these are the inputs the committed skill models were run on, bit
    for bit, and the float64 numbers agree to rounding."""
    q, v, xpos = (np.asarray(PINNED[k]) for k in ("qpos", "qvel", "body_xpos"))
    targets, yaw = _pinned_targets(), float(heading_angle(q[3:7]))
    got = {"current": current_features(q, v, xpos), "target": targets.features(0, q[:2], yaw),
           "hold": targets.features(0, q[:2], yaw, in_place=True)}
    for name, features in got.items():
        expected = np.asarray(PINNED[name])
        np.testing.assert_allclose(features, expected, rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_array_equal(features.astype(np.float32), expected.astype(np.float32), err_msg=name)


def test_the_features_follow_their_documented_layout():
    """Each part of the features from its definition, with the generic rotation helpers."""
    q, v, xpos = (np.asarray(PINNED[k]) for k in ("qpos", "qvel", "body_xpos"))
    yaw = float(heading_angle(q[3:7]))
    unturn = np.broadcast_to(yaw_quat(np.asarray(-yaw)), (len(xpos), 4))
    cur = current_features(q, v, xpos)
    root = quat_normalize(q[3:7] / np.linalg.norm(q[3:7]))
    np.testing.assert_allclose(cur[0:4], quat_normalize(quat_mul(yaw_quat(-heading_angle(root)), root)), atol=1e-12)
    np.testing.assert_allclose(cur[67:].reshape(-1, 3), rotate(unturn, xpos - (xpos[0, 0], xpos[0, 1], 0.0)), atol=1e-12)
    np.testing.assert_allclose(cur[5:8], rotate(unturn[0], v[0:3]), atol=1e-12)
    np.testing.assert_array_equal(cur[8:11], v[3:6])
    targets = _pinned_targets()
    p = targets.parts
    tgt = targets.features(0, q[:2], yaw)
    turn = np.broadcast_to(yaw_quat(p.yaw[0] - yaw), (13, 4))
    shift = rotate(unturn[0], np.append(p.xy[0] - q[:2], 0.0))
    np.testing.assert_allclose(tgt[:39].reshape(-1, 3), rotate(turn, p.body_pos[0]) + shift, atol=1e-12)
    rot = quat_to_mat(yaw_quat(p.yaw[0] - yaw)) @ quat_to_mat(p.body_quat[0])
    np.testing.assert_allclose(tgt[39:117].reshape(13, 2, 3), rot[..., :2].swapaxes(-1, -2), atol=1e-12)
    np.testing.assert_allclose(tgt[117:123], np.concatenate([rotate(turn[0], p.root_linvel[0]), rotate(turn[0], p.root_angvel[0])]), atol=1e-12)
    np.testing.assert_array_equal(tgt[123:], p.hinges[0])


def test_torch_kinematics_matches_mujoco_body_positions(walk_world):
    torch = pytest.importorskip("torch")
    from insactor.controller.training.torch_kinematics import HumanoidFK, heading_frame_bodies

    world, _ = walk_world
    fk = HumanoidFK(world.model, world.index)
    q = torch.tensor(qstate(world.data.qpos[:35], world.data.qvel[:34])[None], dtype=torch.float32)
    pos, _ = heading_frame_bodies(fk, q)
    np.testing.assert_allclose(pos[0].numpy(), body_pos_heading(world.data.qpos, world.data.xpos[world.index.body_ids]), atol=1e-5)


def test_torch_qstate_matches_numpy(walk_world):
    torch = pytest.importorskip("torch")
    from insactor.controller.training import torch_kinematics as tk

    world, ref = walk_world
    qpos = np.concatenate([ref.qpos[::40], [world.data.qpos[:35], PINNED["qpos"]]])
    qvel = np.concatenate([ref.qvel[::40], [world.data.qvel[:34], PINNED["qvel"]]])
    qpos[::2, 3:7] *= -1.02  # the same rotations as unnormalised quaternions of the other sign
    expected = np.asarray([qstate(q, v) for q, v in zip(qpos, qvel)])
    got = tk.qstate(torch.tensor(qpos, dtype=torch.float64), torch.tensor(qvel, dtype=torch.float64))
    np.testing.assert_allclose(got.numpy(), expected, rtol=0, atol=1e-12)


def test_torch_target_features_match_numpy(walk_world):
    torch = pytest.importorskip("torch")
    from insactor.controller.training import torch_kinematics as tk

    world, ref = walk_world
    targets = PlanTargets(TargetParts.of(ref, world.layout))
    parts = targets.parts
    xy, yaw = world.data.qpos[:2].copy(), heading_angle(world.data.qpos[3:7])
    expected = targets.features(20, xy, yaw)
    t = lambda a: torch.tensor(np.asarray(a)[None], dtype=torch.float32)  # noqa: E731
    got = tk.target_features(t(xy), t(yaw), t(parts.xy[20]), t(parts.yaw[20]), t(parts.body_pos[20]),
                             tk.quat_to_mat(t(parts.body_quat[20])), t(parts.root_linvel[20]), t(parts.root_angvel[20]),
                             t(parts.hinges[20]))
    np.testing.assert_allclose(got[0].numpy(), expected, atol=1e-5)


def test_target_seen_from_itself_has_zero_root_offset(walk_world):
    world, ref = walk_world
    targets = PlanTargets(TargetParts.of(ref, world.layout))
    feats = targets.features(12, targets.parts.xy[12], targets.parts.yaw[12])
    np.testing.assert_allclose(feats[0:2], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(feats, targets.features(12, targets.parts.xy[12], targets.parts.yaw[12], in_place=True), atol=1e-15)


def test_current_features_hold_hinge_angles_at_columns_11_to_39(walk_world):
    world, _ = walk_world
    np.testing.assert_array_equal(world_features(world)[11:39], world.data.qpos[7:35])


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
