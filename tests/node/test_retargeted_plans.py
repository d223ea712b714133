"""The planner worker retargets the planner's humanoid plans for a robot that is not the planner's
character (configs/robots/op3.toml): the plan starts where the robot stands (the first one of a
run in its standing pose), reaches its waypoint
at the robot's scale, comes in the robot's own state layout at its control rate, and the humanoid
still gets its own plans untouched."""

import numpy as np
import pytest

from insactor.node.messages import PlanJob, PlanReason
from insactor.node.planner_worker import PlanService
from insactor.planners.motion import move_on_floor
from insactor.robot import builtin_robot_path, load_robot
from insactor.sim.model import build_model, model_index
from insactor.sim.standing import standing_qpos, standing_state
from insactor.sim.state import state_to_qpos_qvel

OP3 = builtin_robot_path("op3")


@pytest.fixture(scope="module")
def op3_service(service):
    return PlanService(service.planner, OP3)


def _standing_job(text: str, xy: tuple[float, float], yaw: float, waypoints=(), reason=PlanReason.INSTRUCTION, seed=0) -> PlanJob:
    robot = load_robot(OP3)
    model = build_model(robot)
    index = model_index(model, robot)
    state = move_on_floor(standing_state(robot, model)[None], index.layout.state, yaw, np.asarray(xy))[0]
    qpos, qvel = state_to_qpos_qvel(model, index, state)
    return PlanJob(1, text, tuple(waypoints), qpos[None, : index.layout.nq], qvel[None, : index.layout.nv], request_tick=10,
                   seed=seed, reason=reason)


def test_the_worker_retargets_only_for_a_robot_that_is_not_the_planners_character(service, op3_service):
    assert service.retargeter is None and op3_service.retargeter is not None


def test_an_op3_plan_starts_where_the_op3_stands_in_its_layout_at_its_control_rate(op3_service):
    result = op3_service.run(_standing_job("a person walks forward", (0.5, -0.2), np.pi / 2))
    assert result.error is None and result.history_frames == 0
    planner_frames = op3_service.planner.manifest.plan_frames
    control_hz = op3_service.robot.control_hz
    assert result.states.shape == (int((planner_frames - 1) * control_hz / 30) + 1, op3_service.index.layout.state.dim)
    assert result.targets.parts.hinges.shape[1] == 20
    np.testing.assert_allclose(result.states[0, :2], (0.5, -0.2), atol=0.01)


def test_an_op3_waypoint_is_reached_at_the_op3s_scale(op3_service):
    goal = (0.8, 0.3)
    result = op3_service.run(_standing_job("a person walks forward", (0.2, 0.1), 0.3, [goal]))
    assert result.error is None
    assert np.linalg.norm(result.states[-1, :2] - goal) < 0.02
    assert result.waypoint_errors_m[0] < 0.02


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_first_plan_of_a_run_starts_from_the_op3s_standing_pose(op3_service, seed):
    result = op3_service.run(_standing_job("a person walks forward", (0.5, -0.2), np.pi / 2, reason=PlanReason.START, seed=seed))
    standing = standing_qpos(op3_service.robot, op3_service.model)[op3_service.index.layout.hinge_qpos]
    assert np.abs(result.targets.parts.hinges[0] - standing).max() < 0.15
