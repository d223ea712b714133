"""Instruction-fidelity evaluation (issue 4, item 8a): a retrieval evaluator trained on the corpus.

As the paper's evaluator (Guo et al.): a motion encoder and a text encoder trained
contrastively so that a motion lies near its captions. On held-out paraphrases it gives
R-precision top-1/2/3 (the true text among 32 candidates), multimodal distance, FID (between
generated and real motion embeddings) and diversity. Each step draws one window per clip group,
so the in-batch negatives are other motions, never the same clip. torch is needed (evaluation
is a training-side tool).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from insactor.planners.corpus import Corpus
from insactor.planners.text_encoder import EMBED_DIM, TextEncoder

CANDIDATES = 32


@dataclass(frozen=True)
class EvaluatorConfig:
    """Sizes and training of the evaluator."""

    embed_dim: int = 64
    width: int = 128
    patch_frames: int = 7
    steps: int = 1000
    lr: float = 1e-3
    temperature: float = 0.1
    seed: int = 0


class MotionEncoder(nn.Module):
    """(B, L, F) normalised windows -> (B, embed_dim): patches, a small transformer, mean pooling."""

    def __init__(self, cfg: EvaluatorConfig, frames: int, features: int):
        super().__init__()
        self.patch = cfg.patch_frames
        self.tokens = frames // cfg.patch_frames
        self.inp = nn.Linear(cfg.patch_frames * features, cfg.width)
        self.pos = nn.Parameter(torch.randn(1, self.tokens, cfg.width) * 0.02)
        layer = nn.TransformerEncoderLayer(cfg.width, 4, 2 * cfg.width, dropout=0.0, batch_first=True, norm_first=True)
        self.body = nn.TransformerEncoder(layer, 2, enable_nested_tensor=False)
        self.out = nn.Linear(cfg.width, cfg.embed_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b = x.shape[0]
        x = x[:, : self.tokens * self.patch].reshape(b, self.tokens, -1)
        return self.out(self.body(self.inp(x) + self.pos).mean(dim=1))


class TextHead(nn.Module):
    """(B, EMBED_DIM) sentence embeddings -> (B, embed_dim)."""

    def __init__(self, cfg: EvaluatorConfig):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(EMBED_DIM, cfg.width), nn.GELU(), nn.Linear(cfg.width, cfg.embed_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


@dataclass
class Evaluator:
    """Trained encoders plus the normalisation they expect."""

    motion: MotionEncoder
    text: TextHead
    mean: np.ndarray
    std: np.ndarray

    def embed_motion(self, windows: np.ndarray) -> np.ndarray:
        """(N, L, F) canonical windows -> (N, embed_dim) unit vectors."""
        x = torch.tensor((np.asarray(windows) - self.mean) / self.std, dtype=torch.float32)
        with torch.no_grad():
            return nn.functional.normalize(self.motion(x), dim=-1).numpy()

    def embed_text(self, texts: list[str]) -> np.ndarray:
        """Texts -> (N, embed_dim) unit vectors."""
        e = torch.tensor(TextEncoder().encode_many(texts))
        with torch.no_grad():
            return nn.functional.normalize(self.text(e), dim=-1).numpy()


def train_evaluator(corpus: Corpus, cfg: EvaluatorConfig = EvaluatorConfig()) -> Evaluator:
    """Contrastive (InfoNCE, both directions) training on the corpus's windows and training captions."""
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    windows = corpus.windows.astype(np.float64)
    mean, std = windows.mean(axis=(0, 1)), np.maximum(windows.std(axis=(0, 1)), 1e-2)
    data = torch.tensor((windows - mean) / std, dtype=torch.float32)
    texts = corpus.caption_list()
    index = {t: i for i, t in enumerate(texts)}
    text_emb = torch.tensor(TextEncoder().encode_many(texts))
    groups = np.array(corpus.groups())
    members = {g: np.flatnonzero(groups == g) for g in sorted(set(groups))}
    motion = MotionEncoder(cfg, data.shape[1], data.shape[2])
    head = TextHead(cfg)
    opt = torch.optim.AdamW(list(motion.parameters()) + list(head.parameters()), lr=cfg.lr)
    labels = torch.arange(len(members))
    for _ in range(cfg.steps):
        idx = np.array([rng.choice(m) for m in members.values()])
        cap = [index[str(rng.choice(corpus.captions[i]))] for i in idx]
        m = nn.functional.normalize(motion(data[idx]), dim=-1)
        t = nn.functional.normalize(head(text_emb[cap]), dim=-1)
        logits = m @ t.T / cfg.temperature
        loss = 0.5 * (nn.functional.cross_entropy(logits, labels) + nn.functional.cross_entropy(logits.T, labels))
        opt.zero_grad()
        loss.backward()
        opt.step()
    return Evaluator(motion.eval(), head.eval(), mean, std)


def frechet_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Fréchet distance between Gaussians fitted to two embedding sets (N, D)."""
    mu_a, mu_b = a.mean(0), b.mean(0)
    ca, cb = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    vals, vecs = np.linalg.eigh(ca)
    root_a = vecs @ np.diag(np.sqrt(np.maximum(vals, 0))) @ vecs.T
    mid = np.linalg.eigvalsh(root_a @ cb @ root_a)
    return float(np.sum((mu_a - mu_b) ** 2) + np.trace(ca) + np.trace(cb) - 2 * np.sum(np.sqrt(np.maximum(mid, 0))))


def retrieval_ranks(motion_emb: np.ndarray, text_emb: np.ndarray, text_clip: list[str], rng: np.random.Generator) -> np.ndarray:
    """Per motion, the rank of its own text among CANDIDATES texts (its own and texts of other clips,
    drawn from `rng`): 0 when its own text is the nearest."""
    clips = np.array(text_clip)
    ranks = np.zeros(len(motion_emb), dtype=int)
    for i in range(len(motion_emb)):
        others = np.flatnonzero(clips != clips[i])
        pool = np.concatenate([[i], rng.choice(others, size=min(CANDIDATES - 1, len(others)), replace=False)])
        dist = np.linalg.norm(text_emb[pool] - motion_emb[i], axis=-1)
        ranks[i] = int(np.sum(dist < dist[0]))
    return ranks


def fidelity(
    motion_emb: np.ndarray, text_emb: np.ndarray, text_clip: list[str], real_emb: np.ndarray, rng: np.random.Generator
) -> dict[str, float]:
    """R-precision top-1/2/3 (true text among CANDIDATES), multimodal distance, FID against `real_emb`, diversity."""
    return fidelity_of_ranks(retrieval_ranks(motion_emb, text_emb, text_clip, rng), motion_emb, text_emb, real_emb, rng)


def fidelity_of_ranks(ranks: np.ndarray, motion_emb: np.ndarray, text_emb: np.ndarray, real_emb: np.ndarray,
                      rng: np.random.Generator) -> dict[str, float]:
    """`fidelity` from the motions' retrieval ranks (`retrieval_ranks`, drawn from the same `rng` first)."""
    n = len(motion_emb)
    pairs = rng.integers(n, size=(300, 2))
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return {
        "r_precision_top1": round(float(np.sum(ranks < 1) / n), 3),
        "r_precision_top2": round(float(np.sum(ranks < 2) / n), 3),
        "r_precision_top3": round(float(np.sum(ranks < 3) / n), 3),
        "multimodal_distance": round(float(np.mean(np.linalg.norm(motion_emb - text_emb, axis=-1))), 4),
        "fid": round(frechet_distance(motion_emb, real_emb), 4),
        "diversity": round(float(np.mean(np.linalg.norm(motion_emb[pairs[:, 0]] - motion_emb[pairs[:, 1]], axis=-1))), 4),
    }


def evaluate_plans(planner, corpus: Corpus, heldout: dict[str, tuple[str, ...]], steps_list: tuple[int, ...], cfg: EvaluatorConfig = EvaluatorConfig(), seed: int = 0) -> dict:
    """Fidelity of plans for every held-out paraphrase at each DDIM step count, next to the real clips' figures."""
    from insactor.planners.motion import continuous_quats
    from insactor.planners.sampler import PlanRequest

    evaluator = train_evaluator(corpus, cfg)
    texts = [t for clip in sorted(heldout) for t in heldout[clip]]
    text_clip = [clip for clip in sorted(heldout) for _ in heldout[clip]]
    text_emb = evaluator.embed_text(texts)
    groups = np.array(corpus.groups())
    recorded = corpus.recorded()
    rng = np.random.default_rng(seed)
    real_idx = [int(rng.choice(np.flatnonzero((groups == c) & recorded))) for c in text_clip]
    real_emb = evaluator.embed_motion(corpus.windows[real_idx])
    reference = evaluator.embed_motion(corpus.windows[recorded])
    out = {"texts": len(texts), "candidates": CANDIDATES, "real": fidelity(real_emb, text_emb, text_clip, reference, np.random.default_rng(seed))}
    for steps in steps_list:
        plans, ms = [], []
        for k, t in enumerate(texts):
            plan = planner.plan(PlanRequest(t, seed=seed + k, ddim_steps=steps))
            plans.append(continuous_quats(plan.states, planner.layout))
            ms.append(plan.latency_ms)
        emb = evaluator.embed_motion(np.stack(plans))
        row = fidelity(emb, text_emb, text_clip, reference, np.random.default_rng(seed))
        row["latency_p50_ms"] = round(float(np.percentile(ms, 50)), 1)
        out[f"ddim_{steps}"] = row
    return out
