"""Executed-motion fidelity: the committed corpus's evaluator applied to state sequences."""

import functools

import numpy as np
import pytest

from insactor.evaluation.episodes import EpisodeResult
from insactor.evaluation.instructions import InstructionsConfig, captions_of, instruction_specs, summarize_instructions
from insactor.evaluation.waypoint import WaypointConfig, summarize_waypoint, waypoint_specs
from insactor.planners import motion
from insactor.planners.corpus import deepmimic_clips

FIGURES = {"r_precision_top1", "r_precision_top2", "r_precision_top3", "multimodal_distance", "fid", "diversity"}


@functools.lru_cache(maxsize=None)
def clips():
    return deepmimic_clips()


def clip_window(name: str) -> np.ndarray:
    """The clip looped (or held) to one 196-frame window."""
    layout = motion.humanoid_layout()
    clip = clips()[name]
    fill = motion.loop_to_length if clip.loop else motion.hold_to_length
    return fill(clip.states, layout, 196)


def test_a_window_does_not_depend_on_where_the_motion_starts_or_which_way_it_faces(scorer):
    layout = motion.humanoid_layout()
    walk = clip_window("humanoid3d_walk")
    moved = motion.move_on_floor(walk, layout, 2.0, np.array([3.0, -4.0]))
    np.testing.assert_allclose(scorer.window(moved), scorer.window(walk), atol=1e-9)
    with pytest.raises(ValueError, match="196 frames"):
        scorer.window(walk[:100])


def test_scores_of_executed_sequences_have_every_figure_in_range(scorer):
    texts, names = ["a person walks", "someone does a cartwheel", "a person jumps"], ["humanoid3d_walk", "humanoid3d_cartwheel", "humanoid3d_jump"]
    figures = scorer.score([clip_window(c) for c in names], texts, names)
    assert set(figures) == FIGURES
    assert 0.0 <= figures["r_precision_top1"] <= figures["r_precision_top2"] <= figures["r_precision_top3"] <= 1.0
    assert figures["fid"] >= 0 and figures["diversity"] > 0
    figures, ranks = scorer.score_real(texts, names)
    assert set(figures) == FIGURES and ranks.shape == (3,)


def test_summaries_with_fidelity_add_the_figures_to_every_row(scorer):
    config = WaypointConfig(episodes=2, seeds=1)
    results = [EpisodeResult(spec=s, fell=False, fell_at_s=None, final_xy=s.goal_xy, goal_error_m=0.0, success=True,
                             goal_reached=True, states=clip_window(s.clip), root_error_m=np.zeros(196), mpjpe_m=np.zeros(196),
                             plans_installed=2, wall_s=0.0) for s in waypoint_specs(config)]
    summary = summarize_waypoint(config, results, scorer)
    assert all(FIGURES <= set(v) for v in summary["variants"])
    icfg = InstructionsConfig(texts=2)
    captions = captions_of(icfg)
    plans = [[clip_window(c.clip) for c in captions]]
    episodes = [EpisodeResult(spec=s, fell=False, fell_at_s=None, final_xy=(0.0, 0.0), goal_error_m=None, success=None,
                              goal_reached=None, states=clip_window(s.clip), root_error_m=np.zeros(196), mpjpe_m=np.zeros(196),
                              plans_installed=1, wall_s=0.0) for s in instruction_specs(icfg)]
    out = summarize_instructions(icfg, episodes, plans, scorer)
    names = [r["name"] for r in out["rows"]]
    assert names == ["real clips", "high-level only", "full system", "no-latent (DReCon-like)", "low-level only"]
    # the high-level row and the physical rows were given the same motion: the same figures
    for key in FIGURES:
        assert out["rows"][1][key] == out["rows"][2][key] == out["rows"][4][key]
    assert out["rows"][2]["fall_rate"]["mean"] == 0.0


def test_instruction_figures_per_family_follow_the_episodes_of_each_clip(scorer):
    icfg = InstructionsConfig(texts=3)
    captions = captions_of(icfg)
    plans = [[clip_window(c.clip) for c in captions]]
    first = captions[0].clip
    mpjpe = {True: np.full(196, 0.05), False: np.full(196, 0.02)}
    episodes = [EpisodeResult(spec=s, fell=s.clip == first, fell_at_s=1.0 if s.clip == first else None, final_xy=(0.0, 0.0),
                              goal_error_m=None, success=None, goal_reached=None, states=clip_window(s.clip),
                              root_error_m=np.r_[np.full(98, 0.1), np.full(98, np.nan)], mpjpe_m=mpjpe[s.clip == first],
                              plans_installed=1, wall_s=0.0) for s in instruction_specs(icfg)]
    out = summarize_instructions(icfg, episodes, plans, scorer)
    assert list(out["families"]) == sorted(c.clip for c in captions)
    full = out["families"][first]["full system"]
    assert (full["episodes"], full["fall_rate"], full["mpjpe_mm"], full["root_error_m"]) == (1, 1.0, 50.0, 0.1)
    other = out["families"][captions[1].clip]["full system"]
    assert (other["fall_rate"], other["mpjpe_mm"]) == (0.0, 20.0)
    # one caption per family here: the rows' R@3 are the means of their families'
    for k, row in ((0, "real clips"), (2, "full system")):
        assert out["rows"][k]["r_precision_top3"]["mean"] == round(
            np.mean([out["families"][c.clip][row]["r_precision_top3"] for c in captions]), 3)
