"""The state estimator against the sim's true state while the skill controller walks the clip."""

import numpy as np
import pytest

from insactor.controller.commands import default_skill_folder
from insactor.controller.reference import reference_from_clip
from insactor.controller.skill_model import SkillModel
from insactor.controller.skill_tracker import SkillTracker
from insactor.datasets.deepmimic import import_clip
from insactor.hal.mujoco_backend import MujocoHal
from insactor.node.estimator import StateEstimator
from insactor.node.session import standing_qpos
from insactor.sim.world import World


@pytest.fixture(scope="module")
def walk_errors(robot):
    """Per tick for 1.5 s: |height error|, xy error, root velocity error, max orientation+hinge error, hinge-rate error."""
    world = World(robot)
    clip = import_clip("humanoid3d_walk", robot)
    world.reset_to_qpos(clip.qpos[0], clip.qvel[0])
    tracker = SkillTracker(world, SkillModel(default_skill_folder("full"), robot), reference_from_clip(clip, robot, model=world.model))
    hal = MujocoHal(robot, world.model, world.data)
    hal.connect()
    hal.arm()
    estimator = StateEstimator(robot, robot.control_dt_s, tuple(world.data.qpos[:2]))
    rows = []
    for tick in range(45):
        est = estimator.update(hal.read(), hal.read_imu())
        q, v = world.data.qpos, world.data.qvel
        rows.append([abs(est.qpos[2] - q[2]), np.linalg.norm(est.qpos[:2] - q[:2]), np.linalg.norm(est.qvel[:3] - v[:3]),
                     np.abs(est.qpos[3:] - q[3:35]).max(), np.abs(est.qvel[3:] - v[3:34]).max()])
        assert not world.fall_status().fallen
        world.step(tracker.targets(tick))
    return np.asarray(rows)


def test_root_height_from_the_lowest_foot_is_within_2_cm(walk_errors):
    assert walk_errors[:, 0].max() < 0.02


def test_leg_odometry_drifts_less_than_10_cm_in_1_5_s_of_walking(walk_errors):
    assert walk_errors[:, 1].max() < 0.10


def test_root_velocity_by_differences_is_off_by_0_15_m_s_typically_and_1_m_s_at_most(walk_errors):
    assert np.median(walk_errors[1:, 2]) < 0.15
    assert walk_errors[1:, 2].max() < 1.0


def test_orientation_hinges_and_rates_are_the_measured_ones(walk_errors):
    assert walk_errors[:, 3].max() < 1e-9
    assert walk_errors[:, 4].max() < 1e-9


def test_standing_pose_has_the_lower_foot_on_the_floor(robot):
    world = World(robot)
    world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
    feet = [g for g in range(world.model.ngeom) if world.model.geom_bodyid[g] in world.index.body_ids[[9, 12]]]
    lowest = min(world.data.geom_xpos[g][2] - world.model.geom_size[g][2] for g in feet)
    assert lowest == pytest.approx(0.0, abs=1e-9)
