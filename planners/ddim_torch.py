"""The DDIM scheduler on torch tensors, for training and distillation (`planners.ddim` is torch-free for the sampler)."""

from __future__ import annotations

import numpy as np
import torch

from insactor.planners.ddim import DDIMScheduler
from insactor.planners.schedule import Schedule


class TorchDDIM(DDIMScheduler):
    """`DDIMScheduler` whose scale tables are float32 tensors on `device`; steps are integer tensors there
    (`timesteps` and `next_timesteps` stay numpy, as `set_timesteps` picks them)."""

    def __init__(self, schedule: Schedule, steps: int, device: torch.device = torch.device("cpu")):
        self.device = device
        super().__init__(schedule, steps)

    def _tables(self, alpha_bar: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """The signal and noise scale tables, square roots taken in float32."""
        ab = torch.tensor(alpha_bar, dtype=torch.float32, device=self.device)
        return ab.sqrt(), (1 - ab).sqrt()
