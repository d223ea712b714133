"""The planners an evaluation episode can give the node, besides the committed diffusion planner:

- `unconditional`: the diffusion planner with the instruction replaced by the null condition (the
  classifier-free guidance's unconditional input), the paper's "InsActor without language";
- `retrieval`: no diffusion at all (the "low-level only" baseline): the instruction is matched to
  the nearest training caption by the planner's own text encoder, and that caption's clip, placed
  where the character stands and facing its way, is handed to the skill controller as the plan.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from insactor.planners import motion
from insactor.planners.corpus import ClipStates, load_captions
from insactor.planners.sampler import Plan, Planner, PlanRequest
from insactor.planners.text_encoder import EMBED_DIM, EncodedText, TextEncoder, clean_text
from insactor.sim.state import StateLayout


class NullTextEncoder:
    """A text encoder that gives every instruction the null condition (all zeros)."""

    def encode(self, text: str) -> EncodedText:
        """The null condition, whatever `text` says."""
        return EncodedText("", self.encode_null())

    def encode_null(self) -> np.ndarray:
        """All zeros, as TextEncoder.encode_null."""
        return np.zeros(EMBED_DIM, dtype=np.float32)


def unconditional_planner(planner: Planner) -> Planner:
    """`planner` made deaf to the instruction: it samples from the unconditional model (waypoints still inpainted)."""
    planner.encoder = NullTextEncoder()
    planner.read.cache_clear()
    return planner


@dataclass(frozen=True)
class CaptionedClip:
    """A training caption and the clip it describes."""

    caption: str
    clip: str


class RetrievalPlanner:
    """Plans by retrieving the clip of the training caption nearest to the instruction (cosine of
    the text embeddings); the clip is looped (or held in its last pose) to fill the plan."""

    def __init__(self, clips: dict[str, ClipStates], layout: StateLayout, plan_frames: int, fps: float):
        captions, _ = load_captions()
        self.entries = [CaptionedClip(c, name) for name, caps in sorted(captions.items()) if name in clips for c in caps.train]
        self.encoder = TextEncoder()
        self.encoder.load()
        self.embeddings = self.encoder.encode_many([clean_text(e.caption) for e in self.entries])
        self.clips = clips
        self.layout = layout
        self.plan_frames = plan_frames
        self.fps = fps

    def retrieve(self, text: str) -> CaptionedClip:
        """The training caption (and its clip) nearest to `text`."""
        scores = self.embeddings @ self.encoder.encode(text).embedding
        return self.entries[int(np.argmax(scores))]

    def plan(self, request: PlanRequest) -> Plan:
        """The retrieved clip after the history (or from the origin, heading 0, without one); waypoints are ignored."""
        t0 = time.perf_counter()
        entry = self.retrieve(request.text)
        clip = self.clips[entry.clip]
        history = request.history if request.history is not None else np.zeros((0, self.layout.dim))
        n = self.plan_frames - len(history)
        fill = motion.loop_to_length if clip.loop else motion.hold_to_length
        window = motion.canonicalise(fill(clip.states, self.layout, n), self.layout)
        if len(history):
            yaw, xy = motion.root_frame(history[-1], self.layout)
            window = motion.move_on_floor(window, self.layout, yaw, xy)
        return Plan(
            states=np.concatenate([history, window]), fps=self.fps, history_frames=len(history), segment_starts=(0,),
            waypoints_xy=(), waypoint_errors_m=(), text=entry.caption, read_as=entry.caption, unknown_words=(),
            latency_ms=(time.perf_counter() - t0) * 1e3, ddim_steps=0, guidance=0.0, sampler=None,
        )
