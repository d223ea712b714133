"""A robot other than the humanoid (tests/foundation/robots/biped.toml: 8 hinges, 7 bodies) runs
through the layout, the sim loop, the skill features, the MuJoCo HAL and the safety layer with
sizes that follow its own joints and bodies."""

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from insactor.errors import ConfigError
from insactor.controller.skill_features import FeatureSizes, body_pos_heading, current_features
from insactor.hal.mujoco_backend import MujocoHal
from insactor.hal.safety import SafetyConfig, SafetyLayer, SafetyState
from insactor.node.estimator import StateEstimator
from insactor.node.features import PlanTargets
from insactor.node.plan_parts import plan_parts
from insactor.robot import load_robot
from insactor.sim.model import build_model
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


class KneesBent:
    """Every hinge at 0 but both knees at `knee_rad`."""

    name = "knees-bent"

    def __init__(self, robot, knee_rad: float):
        self.pose_rad = np.array([knee_rad if j.name.endswith("_knee") else 0.0 for j in robot.joints])

    def targets(self, tick: int) -> np.ndarray:
        return self.pose_rad


def test_the_layout_follows_the_bipeds_8_hinges_and_7_bodies(world):
    layout = world.layout
    assert (layout.n_joints, layout.n_bodies, layout.nq, layout.nv) == (8, 7, 15, 14)
    assert (layout.root_qpos, layout.root_qvel) == (slice(0, 7), slice(0, 6))
    assert (layout.hinge_qpos, layout.hinge_qvel) == (slice(7, 15), slice(6, 14))
    assert layout.body_names == BODIES
    assert (layout.imu_body, layout.foot_bodies) == ("pelvis", ("left_foot", "right_foot"))
    assert layout.state.dim == 7 + 13 * 7 == world.state().shape[0]
    q, v = world.robot_coordinates()
    assert (q.shape, v.shape) == ((15,), (14,))


def test_a_config_that_lists_the_hinges_out_of_tree_order_is_refused(biped):
    swapped = biped.joints[4:] + biped.joints[:4]
    with pytest.raises(ConfigError, match="joints: must list the hinges in the MJCF's tree order: left_hip_pitch, left_hip_roll, left_hip_yaw, left_knee, right_hip_pitch"):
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
    assert (sizes.qstate, sizes.current, sizes.target) == (11 + 2 * 8, 11 + 2 * 8 + 3 * 7, 9 * 7 + 6 + 8)
    q, v = world.robot_coordinates()
    current = current_features(q, v, body_pos_heading(world))
    assert current.shape == (sizes.current,)
    np.testing.assert_array_equal(current[sizes.qstate_hinges], world.joint_positions())
    plan = PlanTargets(plan_parts(world.model, world.index, world.state()[None]))
    target = plan.features(0, q[:2], 0.0)
    assert target.shape == (sizes.target,)
    np.testing.assert_allclose(target[-8:], world.joint_positions(), atol=1e-9)


def test_the_sim_loop_runs_it_and_its_knees_bend_to_the_targets(biped, world):
    summary = run(biped, world, KneesBent(biped, 0.6), RunOptions(seconds=1.0), log=lambda _: None)
    assert (summary.ticks, summary.control_hz, summary.physics_substeps) == (50, 50.0, 10)
    assert summary.sim_seconds == pytest.approx(1.0)
    knees = [biped.joint_names.index(n) for n in ("left_knee", "right_knee")]
    np.testing.assert_allclose(world.joint_positions()[knees], 0.6, atol=0.05)
    assert world.data.qpos[2] < 0.47


def test_the_mujoco_hal_and_the_safety_layer_clip_a_target_beyond_the_knee_limit(biped):
    model = build_model(biped)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    hal = MujocoHal(biped, model, data)
    clock = [0.0]
    safety = SafetyLayer(hal, SafetyConfig(soft_start_s=0.1), clock=lambda: clock[0])
    safety.connect()
    safety.arm()
    knee = biped.joint_names.index("left_knee")
    targets = np.zeros(8)
    targets[knee] = 5.0
    max_step_rad = biped.joints[knee].max_velocity_rad_s * biped.control_dt_s
    commands = []
    for _ in range(20):
        state, imu = safety.read()
        commands.append(safety.write(targets))
        hal.step()
        clock[0] += biped.control_dt_s
    assert state.positions_rad.shape == (8,) and imu.quat_wxyz.shape == (4,)
    assert safety.state is SafetyState.RUNNING
    knee_commands = np.array([c[knee] for c in commands])
    assert np.all(np.diff(knee_commands) <= max_step_rad + 1e-12)
    assert knee_commands[-1] == biped.joints[knee].range_rad[1] == 2.2
    assert data.ctrl[knee] == 2.2
    assert hal.read().positions_rad[knee] > 1.0


def test_the_state_estimator_stands_it_on_its_feet_from_the_hal_readings(biped, world):
    hal = MujocoHal(biped, world.model, world.data)
    hal.connect()
    estimate = StateEstimator(biped).update(hal.read(), hal.read_imu())
    assert (estimate.qpos.shape, estimate.qvel.shape) == ((15,), (14,))
    np.testing.assert_allclose(estimate.qpos, world.data.qpos[:15], atol=1e-9)
