"""Fidelity metrics and kinematic figures on inputs with known answers."""

import numpy as np
import pytest

from insactor.planners import motion
from insactor.planners.kinematics import kinematic_stats, velocity_path_xy
from insactor.planners.synthetic import posed_clip

L = motion.humanoid_layout()


def test_frechet_distance_is_zero_for_the_same_set_and_the_mean_gap_for_a_shift():
    pytest.importorskip("torch")
    from insactor.planners.evaluator import frechet_distance

    a = np.random.default_rng(0).standard_normal((400, 4))
    assert abs(frechet_distance(a, a)) < 1e-9
    assert abs(frechet_distance(a, a + [3.0, 0, 0, 0]) - 9.0) < 1e-9


def test_perfect_embeddings_have_r_precision_one_and_zero_distance():
    pytest.importorskip("torch")
    from insactor.planners.evaluator import fidelity

    emb = np.eye(40)
    result = fidelity(emb, emb, [f"clip{i}" for i in range(40)], emb, np.random.default_rng(0))
    assert (result["r_precision_top1"], result["multimodal_distance"], result["fid"]) == (1.0, 0.0, 0.0)


def test_root_speed_p99_of_a_steady_walk_is_its_speed():
    walk = posed_clip("walk", 30, 1.2, 0.0, 0.3).states
    assert kinematic_stats(walk, L, 30.0).root_speed_p99_m_s == pytest.approx(1.2, abs=1e-9)


def test_heading_step_p99_of_a_steady_turn_is_its_turn_per_frame():
    turn = posed_clip("turn", 60, 1.0, 0.6, 0.3).states
    assert kinematic_stats(turn, L, 30.0).heading_step_p99_deg == pytest.approx(np.degrees(0.6 / 30.0), abs=1e-6)


def test_the_velocity_path_of_a_turning_walk_follows_its_root():
    walk = posed_clip("turn", 60, 1.0, 0.5, 0.3).states
    assert np.abs(velocity_path_xy(walk, L, 30.0) - walk[:, :2]).max() < 0.02


def test_a_root_dragged_sideways_leaves_the_velocity_path_behind():
    walk = posed_clip("walk", 60, 1.0, 0.0, 0.3).states
    dragged = walk.copy()
    dragged[:, 1] += np.linspace(0.0, 2.0, len(walk))
    assert velocity_path_xy(dragged, L, 30.0)[-1] == pytest.approx(walk[-1, :2], abs=0.02)


def test_lowering_a_sequence_shows_as_penetration():
    from insactor.planners.kinematics import foot_corners

    walk = posed_clip("walk", 30, 1.0, 0.0, 0.3).states
    lowest = float(foot_corners(walk, L)[..., 2].min())
    sunk = walk.copy()
    sunk[:, 2] -= 0.5
    sunk[:, L.body_pos] -= np.tile([0.0, 0.0, 0.5], L.n_bodies)
    assert kinematic_stats(sunk, L, 30.0).penetration_max_m == pytest.approx(0.5 - lowest, abs=1e-9)


def test_evaluate_plans_reports_every_step_count_next_to_the_real_clips(tiny_model):
    pytest.importorskip("torch")
    from insactor.planners.corpus import CorpusConfig, build_corpus, heldout_captions
    from insactor.planners.evaluator import EvaluatorConfig, evaluate_plans
    from insactor.planners.sampler import Planner
    from insactor.planners.synthetic import synthetic_clips

    corpus = build_corpus(synthetic_clips(), L, CorpusConfig(plan_frames=32, chain_count=4, speed_factors=(1.0,)))
    held = {k: v for k, v in heldout_captions().items() if k in synthetic_clips()}
    result = evaluate_plans(Planner(tiny_model), corpus, held, (2, 3), EvaluatorConfig(steps=3))
    assert result["texts"] == 9 and set(result) == {"texts", "candidates", "real", "ddim_2", "ddim_3"}
    assert set(result["ddim_2"]) == {"r_precision_top1", "r_precision_top2", "r_precision_top3", "multimodal_distance", "fid", "diversity", "latency_p50_ms"}


def test_feet_hovering_above_the_floor_have_no_contact_and_no_skating_to_measure():
    walk = posed_clip("walk", 30, 1.0, 0.0, 0.3).states
    hovering = walk.copy()
    hovering[:, L.body_pos] += np.tile([0.0, 0.0, 0.1], L.n_bodies)
    on_floor, above = kinematic_stats(walk, L, 30.0), kinematic_stats(hovering, L, 30.0)
    assert on_floor.contact_fraction == 1.0 and on_floor.foot_skate_m_s > 0.5
    assert (above.contact_fraction, above.foot_skate_m_s) == (0.0, 0.0)
