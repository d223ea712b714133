"""The node's fast skill features equal the controller's reference implementation."""

import numpy as np

from insactor.controller.skill_features import body_pos_heading, current_features, target_features
from insactor.node import features
from insactor.node.session import standing_qpos
from insactor.sim.world import World


def _walked_world(robot, seed):
    world = World(robot)
    world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
    rng = np.random.default_rng(seed)
    for _ in range(12):
        world.step(rng.normal(0.0, 0.4, 28))
    return world


def test_current_features_equal_the_controllers(robot):
    for seed in range(3):
        world = _walked_world(robot, seed)
        q, v = world.data.qpos[:35], world.data.qvel[:34]
        expected = current_features(q, v, body_pos_heading(world))
        got = features.current_features(q, v, world.data.xpos[world.index.body_ids])
        np.testing.assert_allclose(got, expected, atol=1e-12)


def test_plan_target_features_equal_the_controllers(robot, service):
    from insactor.planners.sampler import PlanRequest

    from insactor.node.plan_parts import plan_parts

    plan = service.planner.plan(PlanRequest("a person walks forward", seed=1, ddim_steps=2))
    parts = plan_parts(service.model, service.index, plan.states[:20])
    targets = features.PlanTargets(parts)
    cur_xy, cur_yaw = np.array([0.3, -1.2]), 2.5
    for frame in (0, 7, 19):
        np.testing.assert_allclose(targets.features(frame, cur_xy, cur_yaw), parts.features(frame, cur_xy, cur_yaw), atol=1e-12)
    hold = target_features(cur_xy, cur_yaw, cur_xy, cur_yaw, parts.body_pos[4], parts.body_quat[4], parts.root_linvel[4],
                           parts.root_angvel[4], parts.hinges[4])
    np.testing.assert_allclose(targets.features(4, cur_xy, cur_yaw, in_place=True), hold, atol=1e-12)
