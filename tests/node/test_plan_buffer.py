"""Plan checks and the stamped plan buffer."""

import numpy as np
import pytest

from insactor.controller.reference import TargetParts
from insactor.controller.skill_features import PlanTargets
from insactor.node.config import PlanLimits
from insactor.node.messages import PlanResult
from insactor.node.plan_parts import plan_parts
from insactor.node.plan_buffer import PlanBuffer, bad_frames, frame_problems
from insactor.sim.world import World


@pytest.fixture
def targets(robot):
    world = World(robot)
    states = np.repeat(world.state()[None], 10, axis=0)
    return PlanTargets(plan_parts(world.model, world.index, states))


def test_a_clean_plan_has_no_bad_frames(targets):
    assert bad_frames(targets, PlanLimits()) == 0


def test_nan_and_out_of_range_frames_are_counted_one_each(targets):
    p = targets.parts
    p.hinges[2, 5] = np.nan
    p.body_pos[5, 0, 2] = -0.3
    p.xy[7] = (40.0, 0.0)
    p.body_pos[8, 4] = (0.0, 2.5, 1.0)
    assert bad_frames(targets, PlanLimits()) == 4
    assert frame_problems(targets, PlanLimits()) == {"non-finite": 1, "root height": 1, "body distance": 1, "root travel": 1}


def _result(request_tick, history_frames, frames=20):
    parts = TargetParts(np.zeros((frames, 2)), np.zeros(frames), np.zeros((frames, 13, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (frames, 13, 1)),
                        np.zeros((frames, 3)), np.zeros((frames, 3)), np.zeros((frames, 28)))
    return PlanResult(1, request_tick, "start", "t", (), None, PlanTargets(parts), history_frames, (), (), 1.0)


def test_a_plan_is_stamped_so_its_last_history_frame_is_the_request_tick():
    buffer = PlanBuffer()
    buffer.offer(_result(request_tick=10, history_frames=5), due_tick=12)
    assert buffer.install_due(11) is None
    assert buffer.install_due(12).start_tick == 6
    assert buffer.frame_for(12) == 7
    assert buffer.frames_left(12) == 12


def test_a_plan_that_ran_out_gives_no_frame():
    buffer = PlanBuffer()
    buffer.offer(_result(request_tick=0, history_frames=1, frames=20), due_tick=0)
    buffer.install_due(0)
    assert buffer.frame_for(18) == 19
    assert buffer.frame_for(19) is None
    assert buffer.frames_left(19) == 0
