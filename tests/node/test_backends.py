"""The sim backend (the MuJoCo HAL under the safety layer, the true state): its read refreshes
kinematics only, and a run goes through the same states as with a full forward pass before each read."""

import mujoco
import numpy as np

from insactor.controller.skill_features import current_features
from insactor.node.backends import simulated
from insactor.node.session import standing_qpos
from insactor.sim.world import World


def _run(robot, full_forward: bool) -> np.ndarray:
    world = World(robot)
    world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
    backend = simulated(world)
    for k in range(60):
        if full_forward:
            mujoco.mj_forward(world.model, world.data)
        backend.read()
        backend.write(np.full(28, 0.2 * np.sin(0.3 * k)))
        backend.advance(robot.physics_substeps)
    return world.data.qpos.copy()


def test_reading_kinematics_only_leaves_the_simulated_states_unchanged(robot):
    np.testing.assert_array_equal(_run(robot, full_forward=False), _run(robot, full_forward=True))


def test_a_read_sees_the_body_poses_of_the_current_joint_state(robot):
    world = World(robot)
    world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
    backend = simulated(world)
    backend.write(np.full(28, 0.3))
    backend.advance(robot.physics_substeps)
    measured = backend.read()
    mujoco.mj_forward(world.model, world.data)
    data = world.data
    np.testing.assert_array_equal(measured.features, current_features(data.qpos[:35], data.qvel[:34], data.xpos[world.index.body_ids]))
    assert measured.fall == world.fall_status()
