"""The run-time sampler: inpainting pins what it should, replanning chains waypoints, bad requests are refused."""

import numpy as np
import pytest

from insactor.errors import ConfigError, UserError
from insactor.planners.kinematics import velocity_path_xy
from insactor.planners.root_path import root_from_feet
from insactor.planners.sampler import Planner, PlanRequest, SamplerConfig
from insactor.planners.synthetic import posed_clip

N = 32
Q = N // 4


@pytest.fixture(scope="module")
def planner(tiny_model):
    return Planner(tiny_model)


def test_plan_without_waypoint_is_one_plan_long(planner):
    plan = planner.plan(PlanRequest("a person walks forward"))
    assert plan.states.shape == (N, 176) and plan.fps == 30.0 and plan.waypoint_errors_m == ()


def test_start_position_is_pinned_in_the_first_frame(planner):
    plan = planner.plan(PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),)))
    assert np.abs(plan.states[0, :2]).max() < 1e-5


def test_without_waypoint_only_the_first_frame_is_pinned_to_the_origin(planner):
    plan = planner.plan(PlanRequest("a person runs forward"))
    assert np.abs(plan.states[0, :2]).max() < 1e-6
    assert np.abs(plan.states[1:Q, :2]).max() > 1e-3


def test_goal_position_is_pinned_in_the_last_frame(planner):
    plan = planner.plan(PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),)))
    assert np.abs(plan.states[-1, :2] - [2.0, 1.0]).max() < 1e-5
    assert plan.waypoint_errors_m[0] < 1e-5


def test_smooth_inpainting_never_steps_further_than_hard_inpainting(planner):
    request = PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=4)
    hard = Planner(planner.manifest_path, sampler=SamplerConfig(smooth_inpainting=False, root_from_velocity=False)).plan(request).states
    smooth = Planner(planner.manifest_path, sampler=SamplerConfig(root_from_velocity=False)).plan(request).states
    largest_step = lambda s: np.linalg.norm(np.diff(s[:, :2], axis=0), axis=1).max()
    assert largest_step(smooth) <= largest_step(hard)


def test_the_root_follows_the_plans_own_velocity_and_the_goal_offset_is_spread_evenly(planner):
    plan = planner.plan(PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=2))
    drift = plan.states[:, :2] - velocity_path_xy(plan.states, planner.layout, plan.fps)
    assert np.allclose(np.diff(drift, axis=0), drift[-1] / (N - 1), atol=1e-3)
    assert np.abs(plan.states[-1, :2] - [2.0, 1.0]).max() < 1e-9


def test_a_waypoint_plans_body_walks_to_the_goal_so_its_root_needs_no_drift(planner):
    velocity_rooted = Planner(planner.manifest_path, sampler=SamplerConfig(root_from_feet=False))
    plan = velocity_rooted.plan(PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=2))
    path = velocity_path_xy(plan.states, planner.layout, plan.fps)
    assert np.abs(path[-1] - [2.0, 1.0]).max() < 1e-3
    assert np.abs(plan.states[:, :2] - path).max() < 1e-3


def test_a_plans_root_path_is_the_one_rebuilt_from_its_standing_feet(planner):
    request = PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=2)
    velocity_rooted = Planner(planner.manifest_path, sampler=SamplerConfig(root_from_feet=False)).plan(request).states
    expected = root_from_feet(velocity_rooted, planner.layout, planner.manifest.fps, 0, np.array([2.0, 1.0]))
    assert np.allclose(planner.plan(request).states, expected, atol=1e-9)


def test_without_walking_to_the_goal_the_root_drifts_from_its_velocity_path(planner):
    request = PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=2)
    plan = Planner(planner.manifest_path, sampler=SamplerConfig(walk_to_goal=False, root_from_feet=False)).plan(request)
    assert np.abs(plan.states[:, :2] - velocity_path_xy(plan.states, planner.layout, plan.fps)).max() > 0.01


def test_a_plan_records_the_sampler_config_it_was_sampled_with(planner):
    config = SamplerConfig(root_from_feet=False, heading_from_yaw_rate=False)
    assert Planner(planner.manifest_path, sampler=config).plan(PlanRequest("a person walks forward")).sampler == config
    assert planner.plan(PlanRequest("a person walks forward")).sampler == SamplerConfig()


def test_a_waypoint_plan_uses_the_models_waypoint_guidance(planner):
    assert planner.plan(PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),))).guidance == planner.manifest.goal_guidance == 1.0
    assert planner.plan(PlanRequest("a person walks forward")).guidance == planner.manifest.guidance == 2.5


def test_history_frames_are_kept_exactly(planner):
    history = posed_clip("walk", 5, 1.0, 0.3, 0.4).states
    history[:, :2] += [3.0, -1.0]
    plan = planner.plan(PlanRequest("a person walks forward", history=history))
    assert plan.history_frames == 5
    assert np.allclose(plan.states[:5], history, atol=1e-5)


def test_only_the_last_quarter_of_a_long_history_is_used(planner):
    history = posed_clip("walk", 20, 1.0, 0.0, 0.4).states
    plan = planner.plan(PlanRequest("a person walks forward", history=history))
    assert plan.history_frames == Q
    assert np.allclose(plan.states[:Q], history[-Q:], atol=1e-5)


def test_several_waypoints_are_reached_one_after_another(planner):
    wps = ((1.0, 0.0), (1.0, 2.0), (-1.0, 2.0))
    plan = planner.plan(PlanRequest("a person walks forward", waypoints_xy=wps))
    assert len(plan.states) == N + 2 * (N - Q)
    assert plan.segment_starts == (0, N - Q, 2 * (N - Q))
    for start, wp in zip(plan.segment_starts, wps):
        assert np.abs(plan.states[start + N - 1, :2] - wp).max() < 1e-5
    assert plan.final_root_xy == pytest.approx(wps[-1], abs=1e-5)


def test_plan_quaternions_are_unit(planner):
    plan = planner.plan(PlanRequest("a person runs forward"))
    layout = planner.layout
    q = plan.states[:, layout.body_quat].reshape(N, -1, 4)
    assert np.allclose(np.linalg.norm(q, axis=-1), 1.0)


def test_same_seed_same_plan_other_seed_other_plan(planner):
    a = planner.plan(PlanRequest("a person walks forward", seed=3)).states
    b = planner.plan(PlanRequest("a person walks forward", seed=3)).states
    c = planner.plan(PlanRequest("a person walks forward", seed=4)).states
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_guidance_changes_the_plan(planner):
    a = planner.plan(PlanRequest("a person walks forward", guidance=1.0)).states
    b = planner.plan(PlanRequest("a person walks forward", guidance=3.0)).states
    assert not np.allclose(a, b)


def test_unknown_words_are_reported(planner):
    assert planner.plan(PlanRequest("a person walks like a zombie")).unknown_words == ("like", "zombie")


def test_an_inflection_of_a_training_word_is_planned_as_that_word(planner):
    assert "walks" in planner.vocabulary and "walkss" not in planner.vocabulary
    plan = planner.plan(PlanRequest("a person walkss forward", seed=2))
    assert plan.read_as == "a person walks forward" and plan.unknown_words == ("walkss",)
    assert np.array_equal(plan.states, planner.plan(PlanRequest("a person walks forward", seed=2)).states)


def test_far_waypoint_is_refused(planner):
    with pytest.raises(UserError, match="waypoint 1 \\(30, 0\\) is 30.0 m from the previous one"):
        planner.plan(PlanRequest("walk", waypoints_xy=((30.0, 0.0),)))


def test_history_of_the_wrong_width_is_refused(planner):
    with pytest.raises(UserError, match="history must be \\(frames, 176\\) states, got shape \\(4, 10\\)"):
        planner.plan(PlanRequest("walk", history=np.zeros((4, 10))))


def test_corrupt_onnx_file_is_refused(tiny_model, tmp_path):
    import json
    import shutil

    from insactor.hashing import file_sha256

    for f in tiny_model.parent.iterdir():
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "planner.onnx").write_bytes(b"not an onnx model")
    raw = json.loads((tmp_path / "planner.json").read_text())
    raw["onnx_sha256"] = file_sha256(tmp_path / "planner.onnx")
    (tmp_path / "planner.json").write_text(json.dumps(raw))
    with pytest.raises(ConfigError, match="planner.onnx: file: onnxruntime cannot load it"):
        Planner(tmp_path)


def test_a_plan_keeps_every_foot_out_of_the_floor_unless_asked_not_to(planner):
    from insactor.planners.kinematics import foot_corners

    request = PlanRequest("a person walks forward", waypoints_xy=((2.0, 1.0),), seed=2)
    unlifted = Planner(planner.manifest_path, sampler=SamplerConfig(lift_feet_onto_floor=False)).plan(request).states
    assert foot_corners(unlifted, planner.layout)[..., 2].min() < -0.01
    assert foot_corners(planner.plan(request).states, planner.layout)[..., 2].min() > -1e-9


def test_guidance_in_one_batch_of_two_equals_a_call_each_for_the_text_and_the_zero_text(planner):
    rng = np.random.default_rng(0)
    x = rng.standard_normal((N, 176)).astype(np.float32)
    known = np.zeros((N, 176), np.float32)
    mask = np.zeros((N, 176), np.float32)
    mask[0, :2] = 1.0
    text = planner.read("a person walks forward").embedding
    batched = planner.denoise(x, 500, 2.5, planner.denoiser_feeds(text, 2.5, known, mask))
    cond, uncond = (planner.denoise(x, 500, 1.0, planner.denoiser_feeds(v, 1.0, known, mask)) for v in (text, np.zeros_like(text)))
    assert np.allclose(batched, uncond + 2.5 * (cond - uncond), atol=1e-5)


def test_an_instruction_is_embedded_once_and_its_cached_embedding_equals_a_fresh_one(tiny_model, monkeypatch):
    from insactor.planners.text_encoder import TextEncoder, read_in_vocabulary

    fresh = Planner(tiny_model)
    first = fresh.plan(PlanRequest("A person  paces", seed=3))
    calls = []
    encode = fresh.encoder.encode
    monkeypatch.setattr(fresh.encoder, "encode", lambda text: calls.append(text) or encode(text))
    again = fresh.plan(PlanRequest("a person paces", seed=3))
    assert calls == [] and np.array_equal(first.states, again.states) and again.read_as == first.read_as
    expected = TextEncoder().encode(read_in_vocabulary("a person paces", fresh.vocabulary)).embedding
    assert np.array_equal(fresh.read("a person paces").embedding, expected)
