"""The named baseline controller: open-loop PD tracking of a motion clip's joint angles."""

from __future__ import annotations

import numpy as np

from insactor.datasets.deepmimic import Clip


class ClipTrackingBaseline:
    """Feeds a clip's joint angles, tick by tick, as PD targets, ignoring the measured state.

    Looping clips repeat; others hold their last frame. It is a baseline: it has no balance
    feedback, so the character usually falls within a second or two.
    """

    def __init__(self, clip: Clip, joint_qpos_adr: np.ndarray):
        self.clip = clip
        self.targets_rad = clip.qpos[:, joint_qpos_adr]
        self.name = f"baseline:open-loop-pd:{clip.name}"

    def frame_at(self, tick: int) -> int:
        """The clip frame whose angles are the targets at control tick `tick`."""
        n = self.clip.frames
        if self.clip.loop:
            return tick % (n - 1)
        return min(tick, n - 1)

    def targets(self, tick: int) -> np.ndarray:
        """PD targets (rad, config joint order) for control tick `tick`."""
        return self.targets_rad[self.frame_at(tick)]
