"""Retargeting the humanoid's plans onto the OP3 (planners/retarget.py, the [retarget] table of
configs/robots/op3.toml): the standing pose maps onto the OP3's, feet in contact stay still on the
floor, joints stay in their ranges, the root path scales by the configured ratio, velocities are
the poses' differences, and a bad table is refused naming file, field and value."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from insactor.errors import ConfigError
from insactor.planners.kinematics import HUMANOID_FEET, kinematic_stats, model_foot_boxes
from insactor.planners.motion import move_on_floor
from insactor.planners.retarget import Retargeter, world_poses
from insactor.robot import builtin_robot_path, load_robot
from insactor.sim.standing import standing_qpos, standing_state

OP3_TOML = builtin_robot_path("op3")


@pytest.fixture(scope="module")
def retargeter() -> Retargeter:
    return Retargeter(load_robot(OP3_TOML))


@pytest.fixture(scope="module")
def walk():
    from insactor.planners.corpus import deepmimic_clips

    clip = deepmimic_clips()["humanoid3d_walk"]
    return clip.states, clip.fps


@pytest.fixture(scope="module")
def retargeted_walk(retargeter, walk):
    states, fps = walk
    return retargeter.retarget(states, fps)


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = OP3_TOML.read_text()
    assert old in text
    path = tmp_path / "op3.toml"
    path.write_text(text.replace(old, new, 1))
    (tmp_path / "humanoid.toml").write_text((OP3_TOML.parent / "humanoid.toml").read_text())
    (tmp_path / "humanoid.xml").write_text((OP3_TOML.parent / "humanoid.xml").read_text())
    return path


def _standing_character(retargeter: Retargeter, frames: int) -> np.ndarray:
    return np.repeat(retargeter.character_standing_state[None], frames, axis=0)


def test_the_humanoids_standing_pose_becomes_the_op3s_standing_pose(retargeter):
    plan = retargeter.retarget(_standing_character(retargeter, 5), 30.0)
    np.testing.assert_allclose(plan.qpos, np.repeat(standing_qpos(retargeter.robot)[None], 5, axis=0), atol=1e-9)
    np.testing.assert_allclose(plan.states, np.repeat(standing_state(retargeter.robot)[None], 5, axis=0), atol=1e-9)


def test_the_scale_is_the_op3s_standing_hip_height_over_the_humanoids(retargeter):
    def height(robot, layout, body):
        return layout.split(standing_state(robot))["body_pos"][layout.body_names.index(body), 2]

    op3 = height(retargeter.robot, retargeter.layout, "l_hip_pitch_link")
    humanoid = height(retargeter.character, retargeter.character_layout, "left_thigh")
    assert retargeter.scale == pytest.approx(op3 / humanoid, rel=1e-12)
    assert (op3, humanoid) == (pytest.approx(0.2163, abs=1e-4), pytest.approx(0.8814, abs=1e-4))


def test_the_kinematic_tree_poses_bodies_as_mujoco_does(retargeter):
    rng = np.random.default_rng(0)
    model, index = retargeter.model, retargeter.index
    data = mujoco.MjData(model)
    qpos = np.tile(standing_qpos(retargeter.robot), (4, 1))
    qpos[:, index.layout.hinge_qpos] = rng.uniform(retargeter.lower_rad, retargeter.upper_rad, size=(4, len(retargeter.lower_rad)))
    quat = rng.standard_normal((4, 4))
    qpos[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    poses = retargeter._robot_poses(qpos)
    for k, q in enumerate(qpos):
        data.qpos[: len(q)] = q
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(poses.pos[k], data.xpos[index.body_ids], atol=1e-12)
        np.testing.assert_allclose(poses.rot[k], data.xmat[index.body_ids].reshape(-1, 3, 3), atol=1e-12)


def test_a_foot_in_contact_stays_still_and_flat_on_the_floor(retargeter, retargeted_walk):
    corners = model_foot_boxes(retargeter.model, retargeter.robot.foot_bodies)
    held = retargeted_walk.contact
    assert held.any(axis=0).all(), "each foot stands in the walk"
    poses = world_poses(retargeted_walk.states, retargeter.layout)
    for f, i in enumerate(retargeter.feet):
        body = retargeter.key_points[i].robot_body
        foot = corners.bodies.index(retargeter.key_points[i].config.robot_body)
        box = corners.corners_m[foot]
        sole = box[box[:, 2] == box[:, 2].min()]
        sole = poses.pos[:, body, None] + np.einsum("tij,cj->tci", poses.rot[:, body], sole)
        both = held[:-1, f] & held[1:, f]
        assert np.abs(sole[held[:, f]][..., 2]).max() < 1e-5, "the sole of a held foot flat on the floor"
        assert np.abs(np.diff(sole, axis=0)[both]).max() < 1e-5, "a held foot does not move"


def test_the_op3_skates_less_than_the_humanoid_walk_it_copies_for_its_size(retargeter, walk, retargeted_walk):
    states, fps = walk
    human = kinematic_stats(states, retargeter.character_layout, fps)
    robot = kinematic_stats(retargeted_walk.states, retargeter.layout, fps, retargeter.robot_feet)
    assert robot.foot_skate_m_s / retargeter.scale < human.foot_skate_m_s
    assert robot.penetration_max_m < 1e-5
    assert robot.contact_fraction == pytest.approx(human.contact_fraction, abs=0.1)


def test_every_hinge_of_every_retargeted_clip_stays_within_its_range(retargeter):
    from insactor.planners.corpus import deepmimic_clips

    for name, clip in deepmimic_clips().items():
        plan = retargeter.retarget(clip.states, clip.fps)
        hinges = plan.qpos[:, retargeter.index.layout.hinge_qpos]
        assert (hinges >= retargeter.lower_rad).all() and (hinges <= retargeter.upper_rad).all(), name
        assert (plan.limit_margin_rad >= 0).all(), name


def test_the_root_path_is_the_characters_scaled_by_the_configured_ratio(tmp_path):
    path = _variant(tmp_path, 'character_hip_body = "left_thigh"\nrobot_hip_body = "l_hip_pitch_link"', "scale = 0.3")
    retargeter = Retargeter(load_robot(path))
    assert retargeter.scale == 0.3
    standing = _standing_character(retargeter, 1)
    layout = retargeter.character_layout
    path_xy = np.stack([np.linspace(0, 1.2, 20), np.linspace(0, -0.6, 20)], axis=1)
    states = np.concatenate([move_on_floor(standing, layout, 0.0, xy) for xy in path_xy])
    plan = retargeter.retarget(states, 30.0)
    start = plan.states[0, :2]
    np.testing.assert_allclose(plan.states[:, :2] - start, 0.3 * path_xy, atol=1e-9)


def test_velocities_are_the_poses_central_differences(retargeter, retargeted_walk):
    layout = retargeter.layout
    parts = layout.split(retargeted_walk.states)
    world = world_poses(retargeted_walk.states, layout)
    fps = retargeted_walk.fps
    np.testing.assert_allclose(parts["body_linvel"][1:-1, 0], _to_heading(retargeted_walk.states[1:-1],
                               (world.pos[2:, 0] - world.pos[:-2, 0]) * fps / 2), atol=1e-9)


def _to_heading(states: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    from insactor.sim.rotations import heading_angle, rotate, yaw_quat

    return rotate(yaw_quat(-heading_angle(states[:, 3:7])), vectors)


def test_the_robots_foot_boxes_come_from_its_model_and_the_humanoids_match_the_constants(retargeter):
    humanoid = model_foot_boxes(retargeter.character_model, HUMANOID_FEET.bodies)
    np.testing.assert_allclose(humanoid.corners_m, HUMANOID_FEET.corners_m, atol=1e-9)
    op3 = model_foot_boxes(retargeter.model, ("l_ank_roll_link",)).corners_m[0]
    np.testing.assert_allclose(op3.min(axis=0), [-0.0395, -0.0265, -0.0305], atol=1e-6)
    np.testing.assert_allclose(op3.max(axis=0), [0.0875, 0.0515, -0.0225], atol=1e-6)


def test_a_robot_without_a_retarget_table_is_refused_in_one_line():
    with pytest.raises(Exception, match=r"humanoid\.toml: the robot config has no \[retarget\] table"):
        Retargeter(load_robot())


@pytest.mark.parametrize("old, new, message", [
    ("ik_iterations = 8", "ik_iterations = 8\nspeed = 2", "retarget.speed: unknown field"),
    ('match = "orientation"', 'match = "twist"', "retarget.key_points[7].match: must be one of pose, position, orientation, limb, got 'twist'"),
    ('character_from = "left_upper_arm"\n', "", "retarget.key_points[3].character_from: missing (a limb key point needs both ends' bodies)"),
    ('character = "humanoid.toml"', 'character = "nobody.toml"', "retarget.character: no such robot config"),
    ("foot_tilt_scale = 0.0", "foot_tilt_scale = 1.5", "retarget.foot_tilt_scale: must be <= 1, got 1.5"),
    ('character_hip_body = "left_thigh"', 'character_hip_body = "left_thigh"\nscale = 0.3',
     "retarget.scale: give either scale or the hip bodies, not both"),
    ("orientation_weight = 0.03", "orientation_weight = 0.03\nposition_weight = 1.0",
     "retarget.key_points[7].position_weight: an orientation key point matches no position, got 1.0"),
])
def test_a_bad_retarget_table_is_refused_naming_file_field_and_value(tmp_path, old, new, message):
    path = _variant(tmp_path, old, new)
    with pytest.raises(ConfigError) as err:
        load_robot(path)
    assert str(err.value).startswith(f"{path}: {message}")


@pytest.mark.parametrize("old, new, message", [
    ('robot_body = "head_tilt_link"', 'robot_body = "helmet"', "retarget.key_points[7].robot_body: no body 'helmet' of the robot"),
    ('character_body = "head"', 'character_body = "hat"', "retarget.key_points[7].character_body: no body 'hat' of the character"),
    ('character_body = "left_foot"', 'character_body = "left_shin"',
     "retarget.key_points[1].character_body: 'left_shin' is no foot of the character (left_foot, right_foot)"),
    ('robot_hip_body = "l_hip_pitch_link"', 'robot_hip_body = "hip"', "retarget.robot_hip_body: no body 'hip' of the robot"),
])
def test_a_key_point_on_no_such_body_is_refused_when_the_retargeter_is_built(tmp_path, old, new, message):
    path = _variant(tmp_path, old, new)
    with pytest.raises(ConfigError) as err:
        Retargeter(load_robot(path))
    assert str(err.value).startswith(f"{path}: {message}")


def _character_with(retargeter: Retargeter, **hinges_rad: float) -> np.ndarray:
    """The humanoid's standing state with some hinges set, as MuJoCo poses it."""
    from insactor.sim.state import state_from_data

    model, index = retargeter.character_model, retargeter.character_index
    data = mujoco.MjData(model)
    qpos = standing_qpos(retargeter.character)
    for name, angle in hinges_rad.items():
        qpos[index.layout.hinge_qpos.start + retargeter.character.joint_names.index(name)] = angle
    data.qpos[: len(qpos)] = qpos
    mujoco.mj_forward(model, data)
    return state_from_data(model, data, index)


def test_a_twist_of_the_humanoids_arm_about_itself_leaves_the_op3s_arm_where_it_is(retargeter):
    arms = [retargeter.robot.joint_names.index(n) for n in ("l_sho_pitch", "l_sho_roll", "l_el")]
    standing = retargeter.retarget(_character_with(retargeter)[None], 30.0).qpos[0, 7:]
    twisted = retargeter.retarget(_character_with(retargeter, left_shoulder_yaw=0.8)[None], 30.0).qpos[0, 7:]
    np.testing.assert_allclose(twisted[arms], standing[arms], atol=1e-6)


def test_the_humanoid_raising_its_arm_forward_raises_the_op3s_forward(retargeter):
    layout = retargeter.layout
    elbow, shoulder = layout.body_names.index("l_el_link"), layout.body_names.index("l_sho_pitch_link")
    down = layout.split(retargeter.retarget(_character_with(retargeter)[None], 30.0).states[0])["body_pos"]
    raised = retargeter.retarget(_character_with(retargeter, left_shoulder_pitch=-1.5)[None], 30.0).states[0]
    up = layout.split(raised)["body_pos"]
    assert up[elbow, 0] - up[shoulder, 0] > down[elbow, 0] - down[shoulder, 0] + 0.02, "forward"
    assert up[elbow, 2] > up[shoulder, 2] > down[elbow, 2], "from below the shoulder to above it"
