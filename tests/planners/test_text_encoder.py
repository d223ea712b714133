"""The offline text encoder: meaning, and its rules for awkward text."""

import numpy as np
import pytest

from insactor.errors import UserError
from insactor.planners.text_encoder import EMBED_DIM, MAX_INSTRUCTION_CHARS, TextEncoder, clean_text, unknown_words

ENC = TextEncoder()


def cos(a: str, b: str) -> float:
    return float(ENC.encode(a).embedding @ ENC.encode(b).embedding)


@pytest.mark.parametrize(
    "text, paraphrase, unrelated",
    [
        ("a person walks forward slowly", "someone is walking ahead", "a person does a backflip"),
        ("someone throws a punch", "a boxer punches in front of him", "a person crawls on hands and knees"),
        ("a person does a cartwheel", "a gymnast does a cartwheel", "walk forward casually"),
        ("turn left", "a person walks and turns to the left", "a person kicks with the right leg"),
    ],
)
def test_paraphrase_ranks_closer_than_unrelated(text, paraphrase, unrelated):
    assert cos(text, paraphrase) > cos(text, unrelated)


def test_embedding_is_a_float32_unit_vector():
    e = ENC.encode("a person walks forward").embedding
    assert e.shape == (EMBED_DIM,) and e.dtype == np.float32
    assert abs(float(np.linalg.norm(e)) - 1.0) < 1e-5


def test_same_text_same_embedding_after_cleaning():
    assert np.array_equal(ENC.encode("  A Person   WALKS\tforward ").embedding, ENC.encode("a person walks forward").embedding)


@pytest.mark.parametrize("text", ["", "   \n\t "])
def test_empty_text_is_refused(text):
    with pytest.raises(UserError, match="instruction is empty"):
        clean_text(text)


def test_over_long_text_is_refused_with_the_limit():
    with pytest.raises(UserError, match=f"limit is {MAX_INSTRUCTION_CHARS}"):
        clean_text("walk " * 100)


def test_accented_latin_letters_fold_to_ascii():
    assert clean_text("Walk to the café, naïvely") == "walk to the cafe, naively"


def test_non_latin_text_is_refused_naming_the_character():
    with pytest.raises(UserError, match="U\\+6B69"):
        clean_text("a person 歩く")


def test_unknown_words_are_listed_once_in_order():
    assert unknown_words("zombie walks like a zombie blorp", frozenset({"walks", "like", "a"})) == ["zombie", "blorp"]


def test_unknown_words_still_embed():
    assert abs(float(np.linalg.norm(ENC.encode("xqzzv blorp").embedding)) - 1.0) < 1e-5


def test_null_condition_is_zero():
    assert not ENC.encode_null().any()
