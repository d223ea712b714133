"""Errands: walks that start standing, follow the walker clips and stop standing."""

import numpy as np
import pytest

from insactor.planners import motion
from insactor.planners.corpus import CorpusConfig, build_corpus
from insactor.planners.errands import ErrandConfig, draw_errand, pace_times
from insactor.planners.synthetic import synthetic_clips
from insactor.robot import load_robot
from insactor.sim.standing import standing_state

L = motion.humanoid_layout()
CFG = ErrandConfig(count=6)
FRAMES = 196


@pytest.fixture(scope="module")
def standing():
    return standing_state(load_robot())


@pytest.fixture(scope="module")
def errand(standing):
    walkers = {n: c.states for n, c in synthetic_clips().items() if n.startswith("walker_")}
    return draw_errand(walkers, standing, L, FRAMES, 30.0, CFG, np.random.default_rng(3))


def test_pace_starts_and_ends_slow_and_reaches_the_clips_pace_between():
    times, rates = pace_times(120, ramp_frames=24, min_speed=0.2)
    assert rates[0] == pytest.approx(0.2) and rates[-1] == pytest.approx(0.2)
    assert rates.max() == pytest.approx(1.0)
    assert times[0] == 0.0 and times[-1] == 119.0 and np.all(np.diff(times) > 0)


def test_an_errand_fills_the_window_and_starts_in_the_standing_pose(errand, standing):
    assert errand.states.shape == (FRAMES, L.dim)
    assert np.allclose(errand.states[0, L.body_pos], standing[L.body_pos], atol=1e-9)
    assert np.allclose(errand.states[0, :2], 0.0)


def test_an_errand_ends_standing_still_away_from_its_start(errand, standing):
    end = errand.states[-CFG.settle_frames :]
    assert np.allclose(end[:, L.body_pos], standing[L.body_pos], atol=1e-9)
    assert np.allclose(np.diff(end[:, :2], axis=0), 0.0)
    assert np.linalg.norm(end[-1, :2]) > 0.3


def test_the_corpus_captions_errands_as_walks_that_stop(standing):
    corpus = build_corpus(synthetic_clips(), L, CorpusConfig(chain_count=0, speed_factors=(1.0,), errands=CFG), standing=standing)
    errands = [caps for caps, group in zip(corpus.captions, corpus.groups()) if group == "errand"]
    assert len(errands) == CFG.count
    assert all("a person walks over to a spot and stops" in caps for caps in errands)


def test_errands_get_their_share_of_the_training_draws(standing):
    corpus = build_corpus(synthetic_clips(), L, CorpusConfig(chain_count=4, speed_factors=(1.0,), errands=CFG), standing=standing)
    weights = corpus.sampling_weights(chain_share=0.2, errand_share=0.3)
    groups = np.array(corpus.groups())
    assert weights[groups == "errand"].sum() == pytest.approx(0.3)
    assert weights[groups == "chain"].sum() == pytest.approx(0.2)


def test_windows_too_short_for_an_errand_get_none(standing):
    corpus = build_corpus(synthetic_clips(), L, CorpusConfig(plan_frames=32, chain_count=0, speed_factors=(1.0,), errands=CFG), standing=standing)
    assert "errand" not in corpus.groups()


def test_errands_are_not_recorded_motion(standing):
    corpus = build_corpus(synthetic_clips(), L, CorpusConfig(chain_count=4, speed_factors=(1.0,), errands=CFG), standing=standing)
    groups = np.array(corpus.groups())
    assert not corpus.recorded()[groups == "errand"].any()
    assert corpus.recorded()[groups == "humanoid3d_walk"].any()
