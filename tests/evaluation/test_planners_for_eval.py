import numpy as np

from insactor.evaluation.planners_for_eval import NullTextEncoder, RetrievalPlanner, unconditional_planner
from insactor.planners import motion
from insactor.planners.corpus import deepmimic_clips, load_captions
from insactor.planners.sampler import Planner, PlanRequest


def test_the_unconditional_planner_ignores_the_instruction_even_one_planned_before():
    planner = Planner()
    heard = planner.plan(PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=5, ddim_steps=2))
    planner = unconditional_planner(planner)
    a = planner.plan(PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=5, ddim_steps=2))
    b = planner.plan(PlanRequest("someone does a cartwheel", waypoints_xy=((2.0, 1.0),), seed=5, ddim_steps=2))
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.array_equal(a.states, heard.states)
    assert a.read_as == "" and a.text == "a person walks forward"
    assert not NullTextEncoder().encode("anything").embedding.any()


def test_retrieval_plans_a_training_caption_with_its_own_clip_placed_after_the_history():
    layout = motion.humanoid_layout()
    clips = deepmimic_clips()
    planner = RetrievalPlanner(clips, layout, plan_frames=60, fps=30.0)
    captions, _ = load_captions()
    caption = captions["humanoid3d_cartwheel"].train[0]
    assert planner.retrieve(caption).clip == "humanoid3d_cartwheel"
    history = motion.move_on_floor(clips["humanoid3d_walk"].states[:5], layout, 1.0, np.array([2.0, -1.0]))
    plan = planner.plan(PlanRequest(caption, history=history))
    assert plan.states.shape == (60, layout.dim)
    assert plan.history_frames == 5
    np.testing.assert_array_equal(plan.states[:5], history)
    yaw, xy = motion.root_frame(plan.states[5], layout)
    want_yaw, want_xy = motion.root_frame(history[-1], layout)
    assert abs(yaw - want_yaw) < 1e-9 and np.allclose(xy, want_xy, atol=1e-9)
    canon = motion.canonicalise(plan.states[5:], layout)
    np.testing.assert_allclose(canon, motion.canonicalise(clips["humanoid3d_cartwheel"].states[:55], layout), atol=1e-9)
