"""The executed history the planner continues from: a ring of the last measured states."""

from __future__ import annotations

import numpy as np

from insactor.node.backends import Measured


class StateHistory:
    """The measured qpos and qvel of the last `frames` control ticks, since the tick it (re)started at."""

    def __init__(self, frames: int, nq: int, nv: int):
        self.frames = frames
        self._qpos = np.zeros((frames, nq))
        self._qvel = np.zeros((frames, nv))
        self._start_tick = 0

    def record(self, tick: int, measured: Measured) -> None:
        """The state measured at control tick `tick`."""
        slot = tick % self.frames
        self._qpos[slot] = measured.qpos
        self._qvel[slot] = measured.qvel

    def restart(self, tick: int) -> None:
        """Forget what came before control tick `tick` (the character was put somewhere else)."""
        self._start_tick = tick

    def window(self, tick: int) -> tuple[np.ndarray, np.ndarray]:
        """The recorded states up to and including tick `tick`, oldest first: (H, nq), (H, nv)."""
        n = min(tick + 1 - self._start_tick, self.frames)
        order = np.arange(tick - n + 1, tick + 1) % self.frames
        return self._qpos[order], self._qvel[order]
