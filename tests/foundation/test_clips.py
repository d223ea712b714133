"""DeepMimic clip import: all 20 clips, at the control rate, on the floor, replayable."""

import mujoco
import numpy as np
import pytest

from insactor.datasets.deepmimic import CLIP_FILES, clip_states, import_clip, load_clips
from insactor.errors import UserError
from insactor.robot import builtin_robot_path, load_robot
from insactor.sim.model import build_model, model_index
from insactor.sim.state import set_state


@pytest.fixture(scope="module")
def clips():
    return load_clips()


def test_all_20_clips_import_at_30_hz(clips):
    assert len(clips) == 20
    assert {c.fps for c in clips.values()} == {30.0}
    total_s = sum(c.duration_s for c in clips.values())
    assert 39.0 < total_s < 40.5


def test_walk_clip_is_a_1_23_s_loop_moving_about_1_m_per_s(clips):
    walk = clips["humanoid3d_walk"]
    assert walk.loop
    assert walk.frames == 38
    speed = np.linalg.norm(walk.qpos[-1, :2] - walk.qpos[0, :2]) / walk.duration_s
    assert 0.9 < speed < 1.1


def test_joint_angles_stay_inside_the_robot_limits(clips):
    robot = load_robot()
    lo = np.array([j.range_rad[0] for j in robot.joints])
    hi = np.array([j.range_rad[1] for j in robot.joints])
    for clip in clips.values():
        assert np.all(clip.qpos[:, 7:] >= lo) and np.all(clip.qpos[:, 7:] <= hi), clip.name


def test_walk_feet_stay_within_3_cm_of_the_floor_in_stance(clips):
    robot = load_robot()
    model = build_model(robot)
    data = mujoco.MjData(model)
    walk = clips["humanoid3d_walk"]
    stance_heights = []
    for name in ("right_foot", "left_foot"):
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        body = int(model.geom_bodyid[geom])
        for qpos, qvel in zip(walk.qpos, walk.qvel):
            data.qpos[:] = qpos
            data.qvel[:] = qvel
            mujoco.mj_forward(model, data)
            velocity = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, body, velocity, 0)
            if np.linalg.norm(velocity[3:]) < 0.3:
                rot = data.geom_xmat[geom].reshape(3, 3)
                stance_heights.append(data.geom_xpos[geom, 2] - np.abs(rot[2]) @ model.geom_size[geom])
    assert len(stance_heights) > 20
    assert min(stance_heights) >= -0.005
    assert max(stance_heights) < 0.03


def test_kinematic_replay_reproduces_the_clip_joint_angles(clips):
    robot = load_robot()
    model = build_model(robot)
    index = model_index(model, robot)
    data = mujoco.MjData(model)
    clip = clips["humanoid3d_cartwheel"]
    for frame, state in enumerate(clip_states(clip, robot)):
        set_state(model, data, index, state)
        np.testing.assert_allclose(data.qpos[7:], clip.qpos[frame, 7:], atol=1e-8)


def test_clip_states_follow_the_state_layout(clips):
    states = clip_states(clips["humanoid3d_run"])
    layout = model_index(build_model(load_robot()), load_robot()).layout.state
    assert states.shape == (clips["humanoid3d_run"].frames, layout.dim)
    np.testing.assert_allclose(states[:, layout.root_pos], clips["humanoid3d_run"].qpos[:, :3], atol=1e-12)


def test_finite_difference_velocities_integrate_back_to_the_angles(clips):
    clip = clips["humanoid3d_kick"]
    dt_s = 1.0 / clip.fps
    integrated = clip.qpos[0, 7:] + np.cumsum(clip.qvel[:-1, 6:] + clip.qvel[1:, 6:], axis=0) * dt_s / 2
    assert np.abs(integrated[-1] - clip.qpos[-1, 7:]).max() < 0.15


def test_unknown_clip_is_a_user_error_listing_the_known_ones():
    with pytest.raises(UserError, match=r"unknown clip 'zombie'; known clips: humanoid3d_walk"):
        import_clip("zombie")


def test_clip_table_names_the_20_pybullet_files():
    assert len(CLIP_FILES) == 20


@pytest.fixture(scope="module")
def op3():
    return load_robot(builtin_robot_path("op3"))


@pytest.fixture(scope="module")
def op3_clips(op3):
    return load_clips(op3)


def test_a_robot_with_a_retarget_table_gets_every_clip_retargeted_at_its_own_rate(clips, op3, op3_clips):
    nq = model_index(build_model(op3), op3).layout.nq
    assert {c.fps for c in op3_clips.values()} == {op3.control_hz}
    assert {c.qpos.shape[1] for c in op3_clips.values()} == {nq}
    for name, clip in op3_clips.items():
        assert abs(clip.duration_s - clips[name].duration_s) < 1.0 / op3.control_hz, name
        assert clip.loop == clips[name].loop, name


def test_retargeted_clips_keep_the_op3s_hinges_inside_its_ranges(op3, op3_clips):
    lo = np.array([j.range_rad[0] for j in op3.joints])
    hi = np.array([j.range_rad[1] for j in op3.joints])
    for clip in op3_clips.values():
        assert np.all(clip.qpos[:, 7:] >= lo) and np.all(clip.qpos[:, 7:] <= hi), clip.name


def test_the_retargeted_walk_covers_the_humanoids_distance_scaled_to_the_op3(clips, op3, op3_clips):
    from insactor.planners.retarget import Retargeter

    scale = Retargeter(op3).scale
    humanoid, op3_walk = clips["humanoid3d_walk"], op3_clips["humanoid3d_walk"]
    distance_m = np.linalg.norm(op3_walk.qpos[-1, :2] - op3_walk.qpos[0, :2])
    assert distance_m == pytest.approx(scale * np.linalg.norm(humanoid.qpos[-1, :2] - humanoid.qpos[0, :2]), rel=0.05)


def test_retargeted_velocities_integrate_back_to_the_angles(op3_clips):
    clip = op3_clips["walker_turn_left0"]
    dt_s = 1.0 / clip.fps
    integrated = clip.qpos[0, 7:] + np.cumsum(clip.qvel[:-1, 6:] + clip.qvel[1:, 6:], axis=0) * dt_s / 2
    assert np.abs(integrated[-1] - clip.qpos[-1, 7:]).max() < 0.05
