"""Plans as references: training plans start from the standing pose, use training captions only,
and every other one walks to a waypoint in the 6 x 6 m square."""

import numpy as np
import pytest

from insactor.controller.plan_references import caption_texts, training_errands, training_plans
from insactor.sim.standing import standing_state
from insactor.planners.corpus import load_captions
from insactor.robot import load_robot
from insactor.sim.model import build_model, model_index


@pytest.fixture(scope="module")
def robot_model():
    robot = load_robot()
    return robot, build_model(robot)


def test_training_captions_never_include_a_heldout_paraphrase():
    captions, _ = load_captions()
    texts = caption_texts(["humanoid3d_walk", "walker_turn_left0"], 40, heldout=False)
    heldout = set(captions["humanoid3d_walk"].heldout) | set(captions["walker_turn_left0"].heldout)
    assert len(texts) == 40 and not heldout & set(texts)


def test_evaluation_captions_alternate_training_and_heldout():
    captions, _ = load_captions()
    texts = caption_texts(["humanoid3d_walk"], 4, heldout=True)
    assert [t in captions["humanoid3d_walk"].heldout for t in texts] == [False, True, False, True]


def test_training_plans_start_standing_and_every_other_one_has_a_waypoint(robot_model):
    robot, model = robot_model
    refs = training_plans(robot, model, ["humanoid3d_walk"], 2, seed=0)
    stand = standing_state(robot, model)
    assert all(np.allclose(r.states[0], stand, atol=1e-5) for r in refs)
    goal = np.random.default_rng(0).uniform(-3.0, 3.0, size=(2, 2))[1]
    assert np.allclose(refs[1].states[-1, :2], goal, atol=1e-5)
    assert not np.allclose(refs[0].states[-1, :2], goal, atol=0.1)


def test_training_plans_rooted_on_the_feet_take_another_root_path_to_the_same_goal(robot_model):
    robot, model = robot_model
    velocity = training_plans(robot, model, ["humanoid3d_walk"], 2, seed=0, root_from_feet=False)[1].states
    feet = training_plans(robot, model, ["humanoid3d_walk"], 2, seed=0)[1].states
    assert np.allclose(feet[-1, :2], velocity[-1, :2], atol=1e-5)
    assert np.abs(feet[:, :2] - velocity[:, :2]).max() > 0.01
    assert np.array_equal(feet[:, 2:], velocity[:, 2:])


def test_training_errands_start_and_end_in_the_standing_pose(robot_model):
    robot, model = robot_model
    stand = standing_state(robot, model)
    refs = training_errands(robot, model, 2, seed=0)
    assert [r.name.split(":")[0] for r in refs] == ["errand", "errand"]
    assert all(np.allclose(r.states[[0, -1], 7:46], stand[7:46], atol=1e-9) for r in refs)


def test_a_run_with_plans_trains_on_the_clips_then_the_plans(tiny_skill):
    trainer, _ = tiny_skill
    assert [r.name.split(":")[0] for r in trainer.refs] == ["humanoid3d_walk", "plan"]


def test_a_round_scores_failures_by_family_with_a_plan_under_its_captions_clip(tiny_skill):
    trainer, _ = tiny_skill
    assert trainer.families == ["humanoid3d_walk", "humanoid3d_walk"]
    by_family = trainer.history[0]["collect_failures_per_1k_ticks_by_family"]
    collector = trainer.collector
    expected = 1000.0 * collector.failures_per_ref.sum() / collector.ticks_per_ref.sum()
    assert list(by_family) == ["humanoid3d_walk"] and by_family["humanoid3d_walk"] == round(expected, 2)
    assert collector.ticks_per_ref.sum() == len(trainer.buffer)


@pytest.fixture(scope="module")
def op3_model():
    from insactor.robot import builtin_robot_path

    op3 = load_robot(builtin_robot_path("op3"))
    return op3, build_model(op3)


def test_the_op3s_training_plans_are_retargeted_and_reach_the_waypoint_scaled_to_its_size(op3_model):
    from insactor.sim.standing import size_scale

    op3, model = op3_model
    refs = training_plans(op3, model, ["humanoid3d_walk"], 2, seed=0)
    layout = model_index(model, op3).layout.state
    assert {r.states.shape[1] for r in refs} == {layout.dim}
    goal = np.random.default_rng(0).uniform(-3.0, 3.0, size=(2, 2))[1]
    character = training_plans(load_robot(), build_model(load_robot()), ["humanoid3d_walk"], 2, seed=0)[1]
    error_m = np.linalg.norm(refs[1].states[-1, :2] - goal * size_scale(op3))
    assert error_m < max(0.05, 1.5 * size_scale(op3) * np.linalg.norm(character.states[-1, :2] - goal))


def test_the_op3s_training_plans_start_from_its_standing_pose(op3_model):
    from insactor.sim.standing import standing_qpos

    op3, model = op3_model
    hinges = model_index(model, op3).layout.hinge_qpos
    for ref in training_plans(op3, model, ["humanoid3d_walk", "walker_turn_left0"], 4, seed=0):
        assert np.abs(ref.qpos[0, hinges] - standing_qpos(op3)[hinges]).max() < 0.15


def test_the_op3s_errands_start_within_0_1_rad_of_its_standing_pose(op3_model):
    from insactor.sim.standing import standing_qpos

    op3, model = op3_model
    refs = training_errands(op3, model, 1, seed=0)
    assert np.abs(refs[0].qpos[0, 7:] - standing_qpos(op3)[7:]).max() < 0.1  # its feet placed over each contact


def test_sizes_stated_for_the_character_scale_to_the_op3_by_its_leg_length(op3_model):
    from insactor.sim.standing import size_scale

    op3, _ = op3_model
    assert (size_scale(load_robot()), round(size_scale(op3), 4)) == (1.0, 0.2454)
