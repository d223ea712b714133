"""The diffusion noise schedule shared by training (torch) and sampling (numpy): linear betas, as the
official code. The DDIM steps over it: `planners.ddim`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Schedule:
    """Linear beta schedule over `train_steps` steps; `alpha_bar[t]` is the signal fraction kept at step t."""

    train_steps: int = 1000
    beta_start: float = 1e-4
    beta_end: float = 0.02

    @property
    def alpha_bar(self) -> np.ndarray:
        """Cumulative product of (1 - beta_t), float64, shape (train_steps,)."""
        betas = np.linspace(self.beta_start, self.beta_end, self.train_steps, dtype=np.float64)
        return np.cumprod(1.0 - betas)

