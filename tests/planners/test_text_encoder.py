"""The offline text encoder: meaning, and its rules for awkward text."""

import numpy as np
import pytest

from insactor.errors import UserError
from insactor.planners.text_encoder import (
    EMBED_DIM, MAX_INSTRUCTION_CHARS, TextEncoder, clean_text, read_in_vocabulary, unknown_words, vocabulary_form, word_forms,
)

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


def test_word_forms_strip_one_inflection_and_restore_a_dropped_e():
    assert word_forms("paces") == {"paces", "pace", "pac"}
    assert word_forms("taking") == {"taking", "tak", "take"}


def test_word_forms_keep_stems_of_three_letters_or_more():
    assert word_forms("runs") == {"runs", "run"}
    assert word_forms("is") == {"is"}


@pytest.mark.parametrize(
    "word, vocabulary, form",
    [
        ("paces", {"pace", "walks"}, "pace"),
        ("twirls", {"twirl", "twirling"}, "twirl"),
        ("taking", {"take", "walk"}, "take"),
        ("danced", {"dancing", "dance"}, "dance"),
        ("strolls", {"walks", "stroll"}, "stroll"),
    ],
)
def test_vocabulary_form_is_the_inflection_of_the_word_sharing_the_longest_prefix(word, vocabulary, form):
    assert vocabulary_form(word, frozenset(vocabulary)) == form


def test_between_forms_sharing_as_long_a_prefix_the_shorter_is_taken():
    assert vocabulary_form("walking", frozenset({"walked", "walks"})) == "walks"


def test_a_word_with_no_inflection_in_the_vocabulary_has_no_form():
    assert vocabulary_form("zombie", frozenset({"zombies_are", "walk"})) is None


def test_reading_in_vocabulary_replaces_only_unknown_inflections():
    text = read_in_vocabulary("the person paces forward, like a zombie", frozenset({"the", "person", "pace", "forward", "a"}))
    assert text == "the person pace forward, like a zombie"


def test_known_words_are_read_as_they_are():
    vocabulary = frozenset({"walks", "walk", "forward", "a", "person"})
    assert read_in_vocabulary("a person walks forward", vocabulary) == "a person walks forward"


def test_unknown_words_still_embed():
    assert abs(float(np.linalg.norm(ENC.encode("xqzzv blorp").embedding)) - 1.0) < 1e-5


def test_null_condition_is_zero():
    assert not ENC.encode_null().any()
