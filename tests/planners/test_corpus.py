"""Captions and the corpus builder."""

import tomllib

import numpy as np
import pytest

from insactor.errors import ConfigError
from insactor.planners import motion
from insactor.planners.corpus import CAPTIONS_PATH, CorpusConfig, build_corpus, heldout_captions, load_captions, mirror_caption
from insactor.planners.synthetic import synthetic_clips
from insactor.sim.rotations import heading_angle

L = motion.humanoid_layout()
CLIP_NAMES = [f"humanoid3d_{n}" for n in "walk run jump kick punch spin spinkick backflip cartwheel crawl roll dance_a dance_b getup_faceup getup_facedown".split()] + [
    f"walker_{n}" for n in "0walk_forward turn_left0 turn_left1 turn_right0 turn_right1".split()
]
SMALL = CorpusConfig(plan_frames=32, chain_count=8, speed_factors=(1.0, 1.15))


@pytest.fixture(scope="module")
def corpus():
    return build_corpus(synthetic_clips(), L, SMALL)


def test_every_clip_has_at_least_8_training_captions_and_heldout_paraphrases():
    clips, _ = load_captions()
    assert sorted(clips) == sorted(CLIP_NAMES)
    assert all(len(c.train) >= 8 and len(c.heldout) >= 3 for c in clips.values())


def test_heldout_paraphrases_are_never_training_captions():
    clips, _ = load_captions()
    train = {t for c in clips.values() for t in c.train}
    assert not train & {t for c in clips.values() for t in c.heldout}


def test_heldout_paraphrases_stay_out_of_the_corpus(corpus):
    held = {t for caps in heldout_captions().values() for t in caps}
    assert not held & set(corpus.caption_list())


def test_a_clip_with_too_few_captions_is_refused(tmp_path):
    bad = tmp_path / "captions.toml"
    bad.write_text('[humanoid3d_walk]\ntrain = ["walk"]\n')
    with pytest.raises(ConfigError, match="humanoid3d_walk.train: needs at least 8 captions, has 1"):
        load_captions(bad)


def test_mirror_caption_swaps_sides_and_spin_direction():
    assert mirror_caption("turn left, kick with the right leg, spin clockwise") == "turn right, kick with the left leg, spin counterclockwise"
    assert mirror_caption("a person walks forward") == "a person walks forward"


def test_windows_are_canonical_and_full_length(corpus):
    assert corpus.windows.shape[1:] == (32, L.dim) and corpus.windows.dtype == np.float32
    assert np.allclose(corpus.windows[:, 0, :2], 0.0, atol=1e-6)
    assert np.allclose(heading_angle(corpus.windows[:, 0, L.root_quat].astype(float)), 0.0, atol=1e-5)


def test_mirrored_windows_carry_mirrored_captions(corpus):
    i = corpus.sources.index("mirror:walker_turn_left0@1")
    assert "turn right" in corpus.captions[i] and "turn left" not in corpus.captions[i]


def test_chained_walks_turn_both_ways(corpus):
    ends = [float(heading_angle(w[-1, L.root_quat].astype(float))) for w, s in zip(corpus.windows, corpus.sources) if "chain:" in s]
    assert min(ends) < -0.3 and max(ends) > 0.3


def test_hash_is_deterministic_and_follows_the_config(corpus):
    assert build_corpus(synthetic_clips(), L, SMALL).hash == corpus.hash
    assert build_corpus(synthetic_clips(), L, CorpusConfig(plan_frames=32, chain_count=8, speed_factors=(1.0,))).hash != corpus.hash


def test_sampling_gives_each_clip_an_equal_share(corpus):
    w = corpus.sampling_weights(chain_share=0.2)
    groups = np.array(corpus.groups())
    assert abs(w.sum() - 1.0) < 1e-12
    assert abs(w[groups == "chain"].sum() - 0.2) < 1e-12
    shares = [w[groups == g].sum() for g in set(groups) - {"chain"}]
    assert np.allclose(shares, 0.8 / len(shares))


def test_captions_file_is_valid_toml():
    assert "chains" in tomllib.loads(CAPTIONS_PATH.read_text())
