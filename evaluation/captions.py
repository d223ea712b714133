"""The held-out captions that evaluation instructs with: round-robin over clips, so any prefix covers many clips."""

from __future__ import annotations

from dataclasses import dataclass

from insactor.planners.corpus import heldout_captions


@dataclass(frozen=True)
class Caption:
    """A held-out paraphrase and the clip it describes."""

    text: str
    clip: str


def heldout_round_robin(clips: tuple[str, ...] | None = None) -> list[Caption]:
    """Every held-out paraphrase (of `clips` only, when given): each clip's first, then each clip's
    second, ... (clips sorted by name)."""
    heldout = heldout_captions()
    if clips is not None:
        heldout = {c: heldout[c] for c in clips}
    clips = sorted(heldout)
    depth = max(len(v) for v in heldout.values())
    return [Caption(heldout[c][k], c) for k in range(depth) for c in clips if k < len(heldout[c])]
