"""Imposing known plan entries on a predicted x0 without a jump where the known frames end.

Hard inpainting overwrites the known entries and leaves the rest as predicted, so the first
predicted frame after a pinned stretch can sit metres away from it (the plan's root then "jumps").
`SmoothInpainting` adds to every frame a correction that equals (target - prediction) on the known
frames, is interpolated linearly between two known stretches, and beyond the last (or before the
first) known frame is either held (root x, y: the rest of the path moves with it) or faded out
over `fade_frames` (every other feature: the pose drifts back to the prediction). On the known
entries the result equals the target exactly. It is linear, so it works in normalised units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _weights(n_frames: int, known_frames: np.ndarray, fade_frames: int | None) -> np.ndarray:
    """(n_frames, K) weights: row t gives frame t's correction from the K known frames' corrections
    (a known frame's row picks its own: the interpolation between its neighbours lands on it)."""
    w = np.zeros((n_frames, len(known_frames)))
    t = np.arange(n_frames)
    after = np.searchsorted(known_frames, t)
    outside = (after == 0) | (after == len(known_frames))
    edge = np.where(after == 0, 0, len(known_frames) - 1)[outside]
    gap = np.abs(t[outside] - known_frames[edge])
    w[t[outside], edge] = 1.0 if fade_frames is None else np.maximum(0.0, 1.0 - gap / fade_frames)
    k, row = after[~outside], t[~outside]
    a, b = known_frames[k - 1], known_frames[k]
    w[row, k - 1], w[row, k] = (b - row) / (b - a), (row - a) / (b - a)
    return w


@dataclass(frozen=True)
class _Group:
    columns: np.ndarray
    known_frames: np.ndarray
    weights: np.ndarray


class SmoothInpainting:
    """Known entries of an (L, dim) plan imposed by a smooth correction; `held_columns` keep their offset."""

    def __init__(self, known: np.ndarray, held_columns: tuple[int, ...], fade_frames: int):
        n_frames, dim = known.shape
        held = np.zeros(dim, dtype=bool)
        held[list(held_columns)] = True
        patterns: dict[tuple[bytes, bool], list[int]] = {}
        for j in np.flatnonzero(known.any(axis=0)):
            patterns.setdefault((known[:, j].tobytes(), bool(held[j])), []).append(int(j))
        self.groups = []
        for (_, is_held), columns in patterns.items():
            frames = np.flatnonzero(known[:, columns[0]])
            weights = _weights(n_frames, frames, None if is_held else fade_frames)
            self.groups.append(_Group(np.array(columns), frames, weights))

    def apply(self, x0: np.ndarray, target: np.ndarray) -> np.ndarray:
        """`x0` corrected toward `target` (both (L, dim)); equal to it on the known entries."""
        out = x0.copy()
        for g in self.groups:
            rows = np.ix_(g.known_frames, g.columns)
            out[:, g.columns] += g.weights @ (target[rows] - x0[rows])
        return out
