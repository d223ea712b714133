"""The skill model's own limit on how fast its PD targets move: trained with the model, applied
with it at run time.

The decoder's raw targets pass through `last + step * tanh((raw - last) / step)`, where `last` is
the previous tick's applied targets and `step` the robot config's `max_target_step_rad`
(`max_velocity_rad_s` times the control period). The change per skill tick then stays below `step`, so the safety layer's hard rate
clip (the same bound) never has to act, and training sees the targets the servos will get.
"""

from __future__ import annotations

import numpy as np


def soft_rate_limit(raw_rad: np.ndarray, last_rad: np.ndarray, max_step_rad: np.ndarray) -> np.ndarray:
    """`raw_rad` moved toward from `last_rad` by less than `max_step_rad` per joint, smoothly
    (the identity for small changes, saturating at the step)."""
    return last_rad + max_step_rad * np.tanh((raw_rad - last_rad) / max_step_rad)
