"""Instruction text -> a fixed-size unit vector, with a pretrained encoder that ships in a package.

The encoder is WordLlama (`wordllama` on PyPI, MIT): static 256-d token embeddings pooled over a
Llama-2 tokenizer; its weights live inside the installed package, so it loads offline and runs on
numpy (no torch). Rules for the text, applied the same way in training and at run time:

- surrounding and repeated whitespace is collapsed, letters are lower-cased;
- accented Latin letters are folded to ASCII (`café` -> `cafe`); any other non-ASCII character
  is refused with a UserError naming it (the encoder and the captions are English);
- empty text is refused (an unconditional plan is asked for with `encode_null`, not with "");
- text longer than MAX_INSTRUCTION_CHARS characters is refused, not cut silently;
- unknown words are accepted: the tokenizer splits any word into known sub-words, and
  `unknown_words` lists the words the training captions never used, so callers can warn;
- the planner reads an unknown word that is another inflection of a training word as that word
  (`read_in_vocabulary`: "paces" -> "pace", "twirls" -> "twirl"), since the captions it learned
  from are its only grounding of a word's meaning in motion.
"""

from __future__ import annotations

import os
import re
import unicodedata
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from insactor.errors import UserError

ENCODER_ID = "wordllama-0.4.0.post1-l2_supercat-256"
EMBED_DIM = 256
MAX_INSTRUCTION_CHARS = 300
_WORD = re.compile(r"[a-z]+(?:'[a-z]+)?")
_INFLECTION_SUFFIXES = ("ing", "ed", "es", "ly", "s", "d")
_SUFFIXES_THAT_DROP_E = ("ing", "ed")
_MIN_STEM_CHARS = 3


@dataclass(frozen=True)
class EncodedText:
    """One instruction as the planner sees it: the cleaned text and its unit embedding."""

    text: str
    embedding: np.ndarray


def clean_text(text: str) -> str:
    """Apply the text rules above; UserError for empty, over-long or non-Latin text."""
    if not isinstance(text, str):
        raise UserError(f"instruction must be text, got {type(text).__name__}")
    folded = unicodedata.normalize("NFKD", text)
    folded = "".join(c for c in folded if not unicodedata.combining(c))
    for c in folded:
        if ord(c) > 127:
            raise UserError(
                f"instruction has a character the English text encoder cannot read: {c!r} "
                f"(U+{ord(c):04X}); write the instruction in English"
            )
    cleaned = " ".join(folded.lower().split())
    if not cleaned:
        raise UserError("instruction is empty; describe the motion, e.g. \"a person walks forward\"")
    if len(cleaned) > MAX_INSTRUCTION_CHARS:
        raise UserError(f"instruction is {len(cleaned)} characters long; the limit is {MAX_INSTRUCTION_CHARS}")
    return cleaned


def words(text: str) -> list[str]:
    """The lower-case words of a text (letters and inner apostrophes)."""
    return _WORD.findall(text.lower())


def unknown_words(text: str, vocabulary: frozenset[str]) -> list[str]:
    """Words of `text` that are not in `vocabulary` (the training captions' words), in order, once each."""
    seen: list[str] = []
    for w in words(text):
        if w not in vocabulary and w not in seen:
            seen.append(w)
    return seen


def word_forms(word: str) -> frozenset[str]:
    """The word and its candidate stems with one English inflection removed: "paces" -> {paces,
    pace, pac}, "taking" -> {taking, tak, take}; stems shorter than three letters are not formed."""
    forms = {word}
    for suffix in _INFLECTION_SUFFIXES:
        stem = word[: -len(suffix)]
        if word.endswith(suffix) and len(stem) >= _MIN_STEM_CHARS:
            forms.add(stem)
            if suffix in _SUFFIXES_THAT_DROP_E:
                forms.add(stem + "e")
    return frozenset(forms)


@lru_cache(maxsize=4)
def _words_by_form(vocabulary: frozenset[str]) -> dict[str, tuple[str, ...]]:
    """Each form of `word_forms` to the vocabulary words that have it (built once per vocabulary)."""
    index: dict[str, list[str]] = {}
    for v in sorted(vocabulary):
        for form in word_forms(v):
            index.setdefault(form, []).append(v)
    return {form: tuple(words) for form, words in index.items()}


def vocabulary_form(word: str, vocabulary: frozenset[str]) -> str | None:
    """The vocabulary word that is another inflection of `word` (they share a form of `word_forms`),
    the one sharing the longest prefix with it, then the shortest, then the first alphabetically;
    None if there is none."""
    index = _words_by_form(vocabulary)
    related = {v for form in word_forms(word) for v in index.get(form, ())}
    if not related:
        return None
    return min(related, key=lambda v: (-len(os.path.commonprefix([word, v])), len(v), v))


def read_in_vocabulary(text: str, vocabulary: frozenset[str]) -> str:
    """`text` (cleaned) with each unknown word that has a `vocabulary_form` replaced by it."""

    def replace(match: re.Match) -> str:
        w = match.group(0)
        return w if w in vocabulary else (vocabulary_form(w, vocabulary) or w)

    return _WORD.sub(replace, text)


@lru_cache(maxsize=1)
def _model():
    """The WordLlama model from the installed package's own files (never the network)."""
    try:
        import wordllama
        from wordllama import WordLlama
    except ImportError:
        raise UserError("the text encoder package is missing: pip install wordllama==0.4.0.post1") from None
    package_dir = Path(wordllama.__file__).parent
    return WordLlama.load(config="l2_supercat", dim=EMBED_DIM, cache_dir=package_dir, disable_download=True)


class TextEncoder:
    """Encodes instructions into (EMBED_DIM,) float32 unit vectors; `encode_null` is the unconditional one."""

    encoder_id = ENCODER_ID
    dim = EMBED_DIM

    def load(self) -> None:
        """Load the model now (once per process) instead of on the first `encode`."""
        _model()

    def encode(self, text: str) -> EncodedText:
        """Clean and embed one instruction."""
        cleaned = clean_text(text)
        return EncodedText(cleaned, self.encode_many([cleaned])[0])

    def encode_many(self, texts: list[str]) -> np.ndarray:
        """Embed already-cleaned texts as an (N, EMBED_DIM) float32 array of unit vectors."""
        vectors = np.asarray(_model().embed(list(texts), norm=True), dtype=np.float32)
        return vectors.reshape(len(texts), EMBED_DIM)

    def encode_null(self) -> np.ndarray:
        """The condition of an unconditional plan (classifier-free guidance): all zeros."""
        return np.zeros(EMBED_DIM, dtype=np.float32)
