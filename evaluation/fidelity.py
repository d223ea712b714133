"""Instruction fidelity of executed motion: the retrieval evaluator of planners/evaluator.py (text
and motion encoders trained contrastively on the corpus) applied to the simulated states of
episodes, with R-precision top-1/2/3, multimodal distance, FID and diversity from its `fidelity`.

Executed motion is scored exactly as plans are: a (plan_frames, dim) state window, canonicalised
to its first frame (root at the origin, heading 0) with continuous quaternion signs."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insactor.planners import motion
from insactor.planners.corpus import Corpus, CorpusConfig, build_corpus, deepmimic_clips
from insactor.planners.evaluator import Evaluator, EvaluatorConfig, fidelity_of_ranks, retrieval_ranks, train_evaluator


@dataclass
class FidelityScorer:
    """A trained evaluator, the corpus it was trained on and the real motions' embeddings (FID reference)."""

    evaluator: Evaluator
    corpus: Corpus
    reference: np.ndarray
    seed: int = 0

    @classmethod
    def train(cls, plan_frames: int, config: EvaluatorConfig = EvaluatorConfig(), seed: int = 0,
              corpus_config: CorpusConfig | None = None) -> "FidelityScorer":
        """Build the corpus of the DeepMimic clips (the planner's corpus config at `plan_frames` unless
        `corpus_config` says otherwise) and train the evaluator on it (torch, one thread)."""
        import torch

        torch.set_num_threads(1)
        corpus = build_corpus(deepmimic_clips(), motion.humanoid_layout(), corpus_config or CorpusConfig(plan_frames=plan_frames))
        evaluator = train_evaluator(corpus, config)
        reference = evaluator.embed_motion(corpus.windows[corpus.recorded()])
        return cls(evaluator, corpus, reference, seed)

    @property
    def plan_frames(self) -> int:
        """Frames per scored window."""
        return self.corpus.windows.shape[1]

    def window(self, states: np.ndarray) -> np.ndarray:
        """One executed or planned sequence as the evaluator's canonical window (its first plan_frames frames)."""
        if len(states) < self.plan_frames:
            raise ValueError(f"a window needs {self.plan_frames} frames, got {len(states)}")
        layout = self.corpus.layout
        return motion.continuous_quats(motion.canonicalise(np.asarray(states[: self.plan_frames], dtype=float), layout), layout)

    def score(self, sequences: list[np.ndarray], texts: list[str], clips: list[str]) -> dict[str, float]:
        """Fidelity of `sequences` against the captions `texts` (of `clips`, whose differences pick the R-precision negatives)."""
        return self.score_with_ranks(sequences, texts, clips)[0]

    def score_with_ranks(self, sequences: list[np.ndarray], texts: list[str], clips: list[str]) -> tuple[dict[str, float], np.ndarray]:
        """`score`, and each sequence's retrieval rank (0: its caption is the nearest of CANDIDATES)."""
        emb = self.evaluator.embed_motion(np.stack([self.window(s) for s in sequences]))
        return self._fidelity(emb, texts, clips)

    def _fidelity(self, emb: np.ndarray, texts: list[str], clips: list[str]) -> tuple[dict[str, float], np.ndarray]:
        text_emb, rng = self.evaluator.embed_text(texts), np.random.default_rng(self.seed)
        ranks = retrieval_ranks(emb, text_emb, clips, rng)
        return fidelity_of_ranks(ranks, emb, text_emb, self.reference, rng), ranks

    def score_real(self, texts: list[str], clips: list[str]) -> tuple[dict[str, float], np.ndarray]:
        """The same figures and ranks for real motion: for each caption, a seeded random unmirrored window of its clip."""
        groups = np.array(self.corpus.groups())
        recorded = self.corpus.recorded()
        rng = np.random.default_rng(self.seed)
        idx = [int(rng.choice(np.flatnonzero((groups == c) & recorded))) for c in clips]
        return self._fidelity(self.evaluator.embed_motion(self.corpus.windows[idx]), texts, clips)
