"""Episodes of the whole node on real MuJoCo with the committed ONNX models."""

import io

import numpy as np

from insactor.evaluation.episodes import EpisodeSpec, run_episode
from insactor.evaluation.parallel import ProgressBar, run_episodes
from insactor.node.config import NodeConfig

HOLD_TICKS = int(round(NodeConfig().plan_budget_s * 30))


def spec(**kw) -> EpisodeSpec:
    base = dict(variant="t", index=0, seed=3, repeat=0, text="a person walks forward", clip="walker_0walk_forward", ticks=40)
    return EpisodeSpec(**{**base, **kw})


def test_a_goal_reached_by_construction_counts_as_success_and_a_far_one_does_not(resources):
    far = run_episode(spec(goal_xy=(30.0, 30.0)), resources)
    assert far.success is False and far.goal_reached is False and far.goal_error_m > 0.5
    # language only: the goal is not given to the node, so the same seed runs the same motion
    here = run_episode(spec(goal_xy=far.final_xy), resources)
    assert here.success is True and here.goal_reached is True
    assert here.goal_error_m == 0.0
    np.testing.assert_array_equal(here.states, far.states)


def test_an_episode_records_one_state_per_tick_even_after_a_fall_and_tracking_error_while_it_tracks(resources):
    r = run_episode(spec(), resources)
    assert r.states.shape == (40, 176)
    assert r.root_error_m.shape == r.mpjpe_m.shape == (40,)
    assert np.all(np.isnan(r.root_error_m[:HOLD_TICKS]))
    tracked = slice(HOLD_TICKS, 40 if not r.fell else int(round(r.fell_at_s * 30)) - 1)
    assert np.all(np.isfinite(r.root_error_m[tracked])) and np.all(np.isfinite(r.mpjpe_m[tracked]))
    assert r.success is None and r.goal_error_m is None and r.goal_reached is None
    assert r.plans_installed == 1
    assert np.allclose(r.states[:, :2][-1], r.final_xy, atol=1e-9)


def test_episodes_give_the_same_figures_in_worker_processes_as_in_this_one(resources):
    specs = [spec(index=k, seed=k, ticks=20) for k in range(2)]
    here = run_episodes(specs, workers=1, stream=None)
    there = run_episodes(specs, workers=2, stream=None)
    for a, b in zip(here, there):
        assert a.spec == b.spec
        np.testing.assert_array_equal(a.states, b.states)
        assert a.fell == b.fell and a.final_xy == b.final_xy


def test_film_ticks_render_one_frame_each(resources):
    r = run_episode(spec(ticks=10, film_ticks=(0, 9)), resources)
    assert len(r.frames) == 2
    assert r.frames[0].shape == (240, 320, 3) and r.frames[0].dtype == np.uint8
    assert not np.array_equal(r.frames[0], r.frames[1])


def test_the_progress_bar_redraws_one_line_and_ends_it_at_the_total():
    stream = io.StringIO()
    bar = ProgressBar(2, "x", stream)
    bar.advance()
    bar.advance()
    first, second = stream.getvalue().split("\r")[1:]
    assert first.startswith("x [" + "#" * 15 + "." * 15 + "] 1/2 ") and first.endswith(" left")
    assert second.startswith("x [" + "#" * 30 + "] 2/2 ") and second.endswith(" left\n")


def test_a_full_skills_folder_replaces_the_committed_full_model(resources):
    from insactor.controller.commands import committed_skill_folder

    other = run_episode(spec(full_skills_folder=str(committed_skill_folder("no-latent"))), resources)
    baseline = run_episode(spec(skills="no-latent"), resources)
    np.testing.assert_array_equal(other.states, baseline.states)
    assert not np.array_equal(other.states, run_episode(spec(), resources).states)
