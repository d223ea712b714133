"""A robot other than the humanoid (tests/foundation/robots/biped.toml: 6 hinges, 7 bodies) runs
through the layout, the sim loop, the skill features, the MuJoCo HAL and the safety layer with
sizes that follow its own joints and bodies."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from insactor.controller.skill_features import FeatureSizes, PlanTargets, world_features
from insactor.errors import ConfigError
from insactor.hal.mujoco_backend import MujocoHal
from insactor.hal.safety import SafetyConfig, SafetyLayer, SafetyState
from insactor.node.backends import simulated
from insactor.node.estimator import StateEstimator
from insactor.node.plan_parts import plan_parts
from insactor.robot import load_robot
from insactor.sim.runner import RunOptions, run
from insactor.sim.world import World

BIPED = Path(__file__).parent / "robots" / "biped.toml"
BODIES = ("pelvis", "left_thigh", "left_shin", "left_foot", "right_thigh", "right_shin", "right_foot")


@pytest.fixture(scope="module")
def biped():
    return load_robot(BIPED)


@pytest.fixture
def world(biped):
    world = World(biped)
    world.reset_standing()
    return world


class Squat:
    """Both legs bent with the pelvis level and the feet flat: hips at -`bend_rad`, knees at
    2 `bend_rad`, ankles at -`bend_rad`."""

    name = "squat"

    def __init__(self, robot, bend_rad: float):
        share = {"hip_pitch": -1.0, "knee": 2.0, "ankle_pitch": -1.0}
        self.pose_rad = np.array([share[j.name.split("_", 1)[1]] * bend_rad for j in robot.joints])

    def targets(self, tick: int) -> np.ndarray:
        return self.pose_rad


def test_the_layout_follows_the_bipeds_6_hinges_and_7_bodies(world):
    layout = world.layout
    assert (layout.n_joints, layout.n_bodies, layout.nq, layout.nv) == (6, 7, 13, 12)
    assert (layout.root_qpos, layout.root_qvel) == (slice(0, 7), slice(0, 6))
    assert (layout.hinge_qpos, layout.hinge_qvel) == (slice(7, 13), slice(6, 12))
    assert layout.body_names == BODIES
    assert (layout.imu_body, layout.foot_bodies) == ("pelvis", ("left_foot", "right_foot"))
    assert layout.state.dim == 7 + 13 * 7 == world.state().shape[0]
    q, v = world.robot_coordinates()
    assert (q.shape, v.shape) == ((13,), (12,))


def test_a_config_that_lists_the_hinges_out_of_tree_order_is_refused(biped):
    swapped = biped.joints[3:] + biped.joints[:3]
    tree_order = "left_hip_pitch, left_knee, left_ankle_pitch, right_hip_pitch, right_knee, right_ankle_pitch"
    with pytest.raises(ConfigError, match=f"joints: must list the hinges in the MJCF's tree order: {tree_order}"):
        World(dataclasses.replace(biped, joints=swapped))


def test_a_root_body_without_a_free_joint_is_refused(biped, tmp_path):
    mjcf = tmp_path / "biped.xml"
    mjcf.write_text(biped.mjcf_path.read_text().replace('<freejoint name="root"/>', ""))
    with pytest.raises(ConfigError, match="robot.root_body: 'pelvis' needs a free joint, the model's first"):
        World(dataclasses.replace(biped, mjcf_path=mjcf))


def test_a_foot_that_is_not_a_body_of_the_robot_is_refused(biped):
    with pytest.raises(ConfigError, match="robot.foot_bodies: no body 'left_toe' of the robot in biped.xml"):
        World(dataclasses.replace(biped, foot_bodies=("left_toe", "right_foot")))


def test_the_skill_features_follow_its_hinge_and_body_counts(world):
    sizes = FeatureSizes.of(world.layout)
    assert (sizes.qstate, sizes.current, sizes.target) == (11 + 2 * 6, 11 + 2 * 6 + 3 * 7, 9 * 7 + 6 + 6)
    q, _ = world.robot_coordinates()
    current = world_features(world)
    assert current.shape == (sizes.current,)
    np.testing.assert_array_equal(current[sizes.qstate_hinges], world.joint_positions())
    plan = PlanTargets(plan_parts(world.model, world.index, world.state()[None]))
    target = plan.features(0, q[:2], 0.0)
    assert target.shape == (sizes.target,)
    np.testing.assert_allclose(target[-6:], world.joint_positions(), atol=1e-9)
    measured = simulated(world).read()
    assert (measured.qpos.shape, measured.qvel.shape, measured.features.shape) == ((13,), (12,), (sizes.current,))


def test_the_sim_loop_runs_it_into_a_squat_that_lowers_the_pelvis_in_place(biped, world):
    standing_height_m = float(world.data.qpos[2])
    summary = run(biped, world, Squat(biped, 0.4), RunOptions(seconds=1.0), log=lambda _: None)
    assert (summary.ticks, summary.control_hz, summary.physics_substeps, summary.fell) == (50, 50.0, 10, False)
    assert summary.sim_seconds == pytest.approx(1.0)
    np.testing.assert_allclose(world.joint_positions(), Squat(biped, 0.4).pose_rad, atol=0.05)
    thigh_and_shin_m = 0.4
    assert standing_height_m - float(world.data.qpos[2]) == pytest.approx(thigh_and_shin_m * (1 - np.cos(0.4)), abs=0.01)
    np.testing.assert_allclose(summary.final_root_xy, [0.0, 0.0], atol=0.01)


def test_the_mujoco_hal_and_the_safety_layer_clip_a_target_beyond_the_knee_limit(biped):
    world = World(biped)
    data = world.data
    hal = MujocoHal(world)
    clock = [0.0]
    safety = SafetyLayer(hal, SafetyConfig(soft_start_s=0.1), clock=lambda: clock[0])
    safety.connect()
    safety.arm()
    knee = biped.joint_names.index("left_knee")
    targets = np.zeros(6)
    targets[knee] = 5.0
    max_step_rad = biped.joints[knee].max_velocity_rad_s * biped.control_dt_s
    commands = []
    for _ in range(20):
        state, imu = safety.read()
        commands.append(safety.write(targets))
        world.advance(biped.physics_substeps)
        clock[0] += biped.control_dt_s
    assert state.positions_rad.shape == (6,) and imu.quat_wxyz.shape == (4,)
    assert safety.state is SafetyState.RUNNING
    knee_commands = np.array([c[knee] for c in commands])
    assert np.all(np.diff(knee_commands) <= max_step_rad + 1e-12)
    assert knee_commands[-1] == biped.joints[knee].range_rad[1] == 2.2
    assert data.ctrl[knee] == 2.2
    assert hal.read().positions_rad[knee] > 1.0


def test_the_state_estimator_stands_it_on_its_feet_from_the_hal_readings(biped, world):
    hal = MujocoHal(world)
    hal.connect()
    estimate = StateEstimator(biped).update(hal.read(), hal.read_imu())
    assert (estimate.qpos.shape, estimate.qvel.shape) == ((13,), (12,))
    np.testing.assert_allclose(estimate.qpos, world.data.qpos[:13], atol=1e-9)


OWN_JOINT = '<joint name="left_knee" axis="0 1 0" damping="3" range="0 1"/>'
OWN_ACTUATOR_AND_KEY = """<actuator><motor name="knee_motor" joint="left_knee"/></actuator>
  <keyframe><key name="crouch" qpos="0 0 0.4 1 0 0 0 0.5"/></keyframe>"""


def test_an_mjcf_with_its_own_joint_actuator_and_keyframe_builds_with_the_configs_alone(biped, tmp_path):
    mjcf = tmp_path / "biped.xml"
    text = biped.mjcf_path.read_text()
    text = text.replace('<body name="left_shin" pos="0 0 -0.2">', f'<body name="left_shin" pos="0 0 -0.2">{OWN_JOINT}')
    mjcf.write_text(text.replace("</worldbody>", f"</worldbody>{OWN_ACTUATOR_AND_KEY}"))
    world = World(dataclasses.replace(biped, mjcf_path=mjcf))
    model = world.model
    assert (model.njnt, model.nu, model.nkey) == (7, 6, 0)
    knee = biped.joint_names.index("left_knee")
    assert tuple(model.jnt_range[world.index.joint_ids[knee]]) == biped.joints[knee].range_rad == (0.0, 2.2)
    assert model.dof_damping[world.index.qvel_adr[knee]] == 0.0
    assert model.actuator_gainprm[world.index.actuator_ids[knee], 0] == biped.joints[knee].kp
