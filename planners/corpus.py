"""The motion-language corpus: captioned plan windows built from clip state sequences.

Input: clips as (T, dim) state arrays at the plan rate (`ClipStates`), and the hand-written
captions of planners/captions.toml. Output: a `Corpus` of fixed-length windows, each
canonicalised to its first frame (root at the floor origin, heading 0) with continuous
quaternion signs, and the training captions that describe it. Augmentations, all physically
plausible for the humanoid:

- left/right mirroring, with "left"/"right" (and "clockwise"/"counterclockwise") swapped in the captions;
- modest speed changes (`speed_factors`), velocities scaled to match;
- sub-windows every `window_stride_frames` frames; looping clips are continued cycle after cycle
  (each cycle starts where the last ended), others are held in their last pose to fill a window;
- chains of the walker clips (walk forward, turns left/right) cross-faded into longer paths that
  turn toward every direction, with captions from templates;
- heading rotation is built in: every window is canonicalised, so the model never sees the
  world heading (the sampler turns plans into the world frame).

The corpus hash (sha256 of the windows' float32 bytes, the captions and the config) goes into
the model manifest, so a model names the exact data it was trained on. Held-out paraphrases are
read only by `heldout_captions` (evaluation), never by the corpus builder.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from insactor.errors import ConfigError
from insactor.planners import motion
from insactor.planners.errands import ErrandConfig, draw_errand, shortest_window_frames
from insactor.planners.text_encoder import words
from insactor.sim.state import StateLayout

CAPTIONS_PATH = Path(__file__).with_name("captions.toml")
PLAN_FPS = 30.0
WALKER_CLIPS = ("walker_0walk_forward", "walker_turn_left0", "walker_turn_left1", "walker_turn_right0", "walker_turn_right1")
_SWAPS = {"left": "right", "right": "left", "clockwise": "counterclockwise", "counterclockwise": "clockwise"}
PATH_GROUPS = ("chain", "errand")
_SWAP_RE = re.compile(r"\b(" + "|".join(sorted(_SWAPS, key=len, reverse=True)) + r")\b")


@dataclass(frozen=True)
class ClipStates:
    """One motion clip as states at the plan rate."""

    name: str
    states: np.ndarray
    loop: bool
    fps: float = PLAN_FPS


@dataclass(frozen=True)
class CorpusConfig:
    """How windows are cut and augmented; part of the corpus hash."""

    plan_frames: int = 196
    window_stride_frames: int = 8
    speed_factors: tuple[float, ...] = (0.85, 1.0, 1.15)
    mirror: bool = True
    chain_count: int = 240
    chain_blend_frames: int = 6
    chain_cycles: tuple[int, int] = (1, 3)
    errands: ErrandConfig = field(default_factory=ErrandConfig)
    seed: int = 0


@dataclass(frozen=True)
class CaptionSet:
    """Captions of one clip: training ones and held-out paraphrases."""

    train: tuple[str, ...]
    heldout: tuple[str, ...]


@dataclass(frozen=True)
class ChainCaptions:
    """Templates and per-clip phrases that caption chained walker paths, and the templates of
    errands (walks that stop): one clip ({a}), two clips ({a}, {b}), and captions for any errand."""

    templates: tuple[str, ...]
    phrases: dict[str, tuple[str, ...]]
    stop_templates: tuple[str, ...] = ()
    stop_pair_templates: tuple[str, ...] = ()
    stop_any: tuple[str, ...] = ()


@dataclass
class Corpus:
    """Captioned windows: `windows` (N, plan_frames, dim) float32, canonicalised; one caption tuple and source per window."""

    windows: np.ndarray
    captions: list[tuple[str, ...]]
    sources: list[str]
    config: CorpusConfig
    layout: StateLayout
    hash: str = ""
    vocabulary: frozenset[str] = field(default_factory=frozenset)

    def groups(self) -> list[str]:
        """The clip each window comes from, mirroring and speed left out ("chain" for chained walks,
        "errand" for walks that stop)."""
        return [next((g for g in PATH_GROUPS if g + ":" in s), s.split("@")[0].removeprefix("mirror:")) for s in self.sources]

    def recorded(self) -> np.ndarray:
        """Which windows are cut from a clip as recorded (not mirrored, not a chain or an errand): the
        real motions that fidelity figures compare against."""
        groups = self.groups()
        return np.array([not s.startswith("mirror:") and g not in PATH_GROUPS for s, g in zip(self.sources, groups)])

    def sampling_weights(self, chain_share: float = 0.2, errand_share: float = 0.2) -> np.ndarray:
        """Probabilities that give the chained walks `chain_share` in all, the errands `errand_share`,
        and every clip the same share of the rest."""
        groups = self.groups()
        counts: dict[str, int] = {}
        for g in groups:
            counts[g] = counts.get(g, 0) + 1
        path_share = {"chain": chain_share, "errand": errand_share}
        fixed = {g: path_share[g] for g in PATH_GROUPS if g in counts}
        clip_groups = [g for g in counts if g not in fixed]
        rest = 1.0 - sum(fixed.values()) if clip_groups else 0.0
        share = {**fixed, **{g: rest / len(clip_groups) for g in clip_groups}}
        w = np.array([share[g] / counts[g] for g in groups])
        return w / w.sum()

    def caption_list(self) -> list[str]:
        """Every distinct training caption, sorted."""
        return sorted({c for caps in self.captions for c in caps})


def mirror_caption(text: str) -> str:
    """The caption of the mirrored motion: left <-> right, clockwise <-> counterclockwise."""
    return _SWAP_RE.sub(lambda m: _SWAPS[m.group(1)], text)


def load_captions(path: Path = CAPTIONS_PATH) -> tuple[dict[str, CaptionSet], ChainCaptions]:
    """Read the captions file; ConfigError naming the field when a clip has fewer than 8 or a list is malformed."""
    try:
        raw = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(path, "file", f"cannot read captions ({exc})") from None
    chains_raw = raw.pop("chains", {"templates": [], "phrases": {}})
    clips: dict[str, CaptionSet] = {}
    for name, table in raw.items():
        train, heldout = table.get("train"), table.get("heldout", [])
        if not isinstance(train, list) or not all(isinstance(c, str) and c.strip() for c in train):
            raise ConfigError(path, f"{name}.train", "must be a list of non-empty strings")
        if len(train) < 8:
            raise ConfigError(path, f"{name}.train", f"needs at least 8 captions, has {len(train)}")
        if set(train) & set(heldout):
            raise ConfigError(path, f"{name}.heldout", "repeats a training caption")
        clips[name] = CaptionSet(tuple(train), tuple(heldout))
    chains = ChainCaptions(
        templates=tuple(chains_raw.get("templates", ())),
        phrases={k: tuple(v) for k, v in chains_raw.get("phrases", {}).items()},
        stop_templates=tuple(chains_raw.get("stop_templates", ())),
        stop_pair_templates=tuple(chains_raw.get("stop_pair_templates", ())),
        stop_any=tuple(chains_raw.get("stop_any", ())),
    )
    return clips, chains


def heldout_captions(path: Path = CAPTIONS_PATH) -> dict[str, tuple[str, ...]]:
    """Held-out paraphrases per clip, for evaluation only."""
    return {name: caps.heldout for name, caps in load_captions(path)[0].items()}


def _windows_of(states: np.ndarray, layout: StateLayout, loop: bool, cfg: CorpusConfig) -> list[np.ndarray]:
    """Sub-windows of one (possibly looped or held) sequence, each canonicalised with continuous quaternions."""
    n = cfg.plan_frames
    if loop:
        cycle = len(states)
        long = motion.loop_to_length(states, layout, n + cycle)
        starts = range(0, max(cycle - 1, 1), cfg.window_stride_frames)
    else:
        long = motion.hold_to_length(states, layout, max(n, len(states)))
        starts = range(0, max(len(states) - n // 2, 1), cfg.window_stride_frames)
    out = []
    for s in starts:
        w = long[s : s + n]
        if len(w) < n:
            w = motion.hold_to_length(w, layout, n)
        out.append(motion.continuous_quats(motion.canonicalise(w, layout), layout))
    return out


def _chain_windows(
    clips: dict[str, ClipStates], chains: ChainCaptions, caps: dict[str, CaptionSet], layout: StateLayout, cfg: CorpusConfig
) -> tuple[list[np.ndarray], list[tuple[str, ...]], list[str]]:
    """Random chains of walker clips cut to one window, with template captions."""
    names = [n for n in WALKER_CLIPS if n in clips]
    if not names or cfg.chain_count <= 0:
        return [], [], []
    rng = np.random.default_rng(cfg.seed)
    windows, captions, sources = [], [], []
    for _ in range(cfg.chain_count):
        order: list[str] = []
        seq = None
        while seq is None or len(seq) < cfg.plan_frames:
            name = str(rng.choice(names))
            cycles = int(rng.integers(cfg.chain_cycles[0], cfg.chain_cycles[1] + 1))
            part = motion.loop_to_length(clips[name].states, layout, cycles * len(clips[name].states))
            seq = part if seq is None else motion.append_aligned(seq, part, layout, cfg.chain_blend_frames)
            if not order or order[-1] != name:
                order.append(name)
        w = motion.continuous_quats(motion.canonicalise(seq[: cfg.plan_frames], layout), layout)
        mirrored = cfg.mirror and bool(rng.integers(2))
        if mirrored:
            w = motion.continuous_quats(motion.mirror(w, layout), layout)
        if len(order) == 1:
            texts = caps[order[0]].train if order[0] in caps else chains.phrases.get(order[0], ())
        else:
            a, b = chains.phrases.get(order[0], ()), chains.phrases.get(order[1], ())
            texts = tuple(t.format(a=pa, b=pb) for t in chains.templates for pa in a[:2] for pb in b[:2])
        if mirrored:
            texts = tuple(mirror_caption(t) for t in texts)
        if texts:
            windows.append(w)
            captions.append(tuple(texts))
            sources.append(("mirror:" if mirrored else "") + "chain:" + "+".join(order))
    return windows, captions, sources


def _errand_windows(
    clips: dict[str, ClipStates], chains: ChainCaptions, layout: StateLayout, cfg: CorpusConfig, standing: np.ndarray | None
) -> tuple[list[np.ndarray], list[tuple[str, ...]], list[str]]:
    """Errands (`planners.errands`) over the walker clips, captioned with the stop templates."""
    names = [n for n in WALKER_CLIPS if n in clips]
    if not names or cfg.errands.count <= 0 or cfg.plan_frames < shortest_window_frames(cfg.errands):
        return [], [], []
    if standing is None:
        from insactor.robot import load_robot
        from insactor.sim.standing import standing_state

        standing = standing_state(load_robot())
    rng = np.random.default_rng([cfg.seed, 1])
    walkers = {n: clips[n].states for n in names}
    windows, captions, sources = [], [], []
    for _ in range(cfg.errands.count):
        errand = draw_errand(walkers, standing, layout, cfg.plan_frames, PLAN_FPS, cfg.errands, rng)
        w, order = errand.states, errand.order
        a = chains.phrases.get(order[0], ())
        if len(order) == 1:
            texts = tuple(t.format(a=pa) for t in chains.stop_templates for pa in a[:2])
        else:
            b = chains.phrases.get(order[1], ())
            texts = tuple(t.format(a=pa, b=pb) for t in chains.stop_pair_templates for pa in a[:2] for pb in b[:2])
        texts += chains.stop_any
        mirrored = cfg.mirror and bool(rng.integers(2))
        if mirrored:
            w = motion.continuous_quats(motion.mirror(w, layout), layout)
            texts = tuple(mirror_caption(t) for t in texts)
        if texts:
            windows.append(w)
            captions.append(texts)
            sources.append(("mirror:" if mirrored else "") + "errand:" + "+".join(order))
    return windows, captions, sources


def build_corpus(
    clips: dict[str, ClipStates],
    layout: StateLayout,
    cfg: CorpusConfig = CorpusConfig(),
    captions_path: Path = CAPTIONS_PATH,
    captions: dict[str, CaptionSet] | None = None,
    standing: np.ndarray | None = None,
) -> Corpus:
    """All captioned windows of the clips that have captions, plus their augmentations, and the corpus hash.

    Captions come from `captions_path`, or from `captions` (e.g. an imported dataset's texts).
    Errands start and stop in `standing` (default: the built-in humanoid's standing pose).
    """
    caps, chains = load_captions(captions_path)
    if captions is not None:
        caps = captions
    windows: list[np.ndarray] = []
    captions = []
    sources: list[str] = []
    for name in sorted(clips):
        if name not in caps:
            continue
        clip = clips[name]
        if abs(clip.fps - PLAN_FPS) > 1e-6:
            raise ConfigError(name, "fps", f"clips must be at {PLAN_FPS} Hz, got {clip.fps}")
        variants = [(clip.states, caps[name].train, name)]
        if cfg.mirror:
            variants.append((motion.mirror(clip.states, layout), tuple(mirror_caption(c) for c in caps[name].train), "mirror:" + name))
        for states, texts, source in variants:
            for factor in cfg.speed_factors:
                sped = states if factor == 1.0 else motion.change_speed(states, layout, factor)
                for w in _windows_of(sped, layout, clip.loop, cfg):
                    windows.append(w)
                    captions.append(tuple(texts))
                    sources.append(f"{source}@{factor:g}")
    for cw, cc, cs in (_chain_windows(clips, chains, caps, layout, cfg), _errand_windows(clips, chains, layout, cfg, standing)):
        windows += cw
        captions += cc
        sources += cs
    if not windows:
        raise ConfigError(captions_path, "clips", "no clip has captions; nothing to train on")
    stacked = np.stack(windows).astype(np.float32)
    vocab = frozenset(w for caps_ in captions for c in caps_ for w in words(c))
    corpus = Corpus(stacked, captions, sources, cfg, layout, vocabulary=vocab)
    corpus.hash = corpus_hash(corpus)
    return corpus


def corpus_hash(corpus: Corpus) -> str:
    """sha256 over the windows, their captions and sources, the config and the state layout."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(corpus.windows, dtype=np.float32).tobytes())
    meta = {"captions": corpus.captions, "sources": corpus.sources, "config": asdict(corpus.config), "bodies": corpus.layout.body_names}
    h.update(json.dumps(meta, sort_keys=True).encode())
    return "sha256:" + h.hexdigest()


def deepmimic_clips() -> dict[str, ClipStates]:
    """The 20 DeepMimic clips from insactor.datasets.deepmimic as states at the plan rate."""
    from insactor.datasets import deepmimic

    out = {}
    for name, clip in deepmimic.load_clips().items():
        out[name] = ClipStates(name, np.asarray(deepmimic.clip_states(clip), dtype=float), bool(clip.loop), float(clip.fps))
    return out
