"""The DDIM scheduler (eta = 0) for a denoiser that predicts x0, over a `Schedule`: which training
steps a sampler visits, one step from a noisy plan toward the clean one, and the forward noising that
training draws x_t from. numpy only; `ddim_torch.TorchDDIM` is the same scheduler on torch tensors.

Sampling with it:

    scheduler = DDIMScheduler(schedule, steps)
    for t, t_next in zip(scheduler.timesteps, scheduler.next_timesteps):
        x = scheduler.step(denoiser(x, t), t, x, t_next)

The last visited step moves to CLEAN_STEP, where alpha_bar is 1, so its step returns the predicted
x0 itself: any number of steps runs the same loop.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from insactor.planners.schedule import Schedule

Array = Any
"""A numpy array (the sampler) or a torch tensor (`ddim_torch.TorchDDIM`, training)."""
Step = Any
"""A training step: an integer, or integer array or tensor with one step per plan of a batch."""

CLEAN_STEP = -1
"""The step where sampling ends, the clean plan (alpha_bar 1); the tables hold it last, so -1 indexes it."""


class DDIMScheduler:
    """Deterministic DDIM over `schedule`, visiting `steps` training steps (`set_timesteps`).

    A step `t` is an integer, or an integer array with one step per plan of a batch (broadcast over
    the plan's other axes). `sqrt_alpha_bar[t]` and `sqrt_one_minus_alpha_bar[t]` are the signal and
    noise scales of x_t = sqrt(alpha_bar_t) x0 + sqrt(1 - alpha_bar_t) noise, CLEAN_STEP included."""

    def __init__(self, schedule: Schedule, steps: int):
        self.schedule = schedule
        self.sqrt_alpha_bar, self.sqrt_one_minus_alpha_bar = self._tables(np.append(schedule.alpha_bar, 1.0))
        self.set_timesteps(steps)

    def _tables(self, alpha_bar: np.ndarray) -> tuple[Array, Array]:
        """The signal and noise scale tables, float64 (`alpha_bar` ends with the clean step's 1)."""
        return np.sqrt(alpha_bar), np.sqrt(1.0 - alpha_bar)

    def set_timesteps(self, steps: int) -> None:
        """Visit `steps` training steps, evenly spaced from the noisiest (train_steps - 1) down to 0:
        `timesteps` in the order visited, `next_timesteps` the step each moves to (CLEAN_STEP after the last)."""
        train_steps = self.schedule.train_steps
        if not 1 <= steps <= train_steps:
            raise ValueError(f"DDIM steps must be in 1..{train_steps}, got {steps}")
        visited = np.unique(np.round(np.linspace(0, train_steps - 1, steps)).astype(np.int64))[::-1].copy()
        self.timesteps = visited
        self.next_timesteps = np.append(visited[1:], CLEAN_STEP)

    def add_noise(self, x0: Array, noise: Array, t: Step) -> Array:
        """`x0` noised to step t: sqrt(alpha_bar_t) x0 + sqrt(1 - alpha_bar_t) noise."""
        return self._at(self.sqrt_alpha_bar, t, x0) * x0 + self._at(self.sqrt_one_minus_alpha_bar, t, x0) * noise

    def noise_in(self, x_t: Array, x0: Array, t: Step) -> Array:
        """The noise x_t at step t carries around the predicted x0: (x_t - sqrt(alpha_bar_t) x0) / sqrt(1 - alpha_bar_t)."""
        return (x_t - self._at(self.sqrt_alpha_bar, t, x0) * x0) / self._at(self.sqrt_one_minus_alpha_bar, t, x0)

    def step(self, x0: Array, t: Step, x_t: Array, t_next: Step) -> Array:
        """One DDIM step: x at step t_next from x_t at step t and the denoiser's predicted x0 (x0
        noised to t_next with the noise x_t carries; x0 itself at CLEAN_STEP)."""
        return self.add_noise(x0, self.noise_in(x_t, x0, t), t_next)

    def x0_reaching(self, x_t: Array, x_next: Array, t: Step, t_next: Step) -> Array:
        """The predicted x0 whose `step` from x_t at step t lands on x_next at step t_next."""
        along = self._at(self.sqrt_one_minus_alpha_bar, t_next, x_t) / self._at(self.sqrt_one_minus_alpha_bar, t, x_t)
        signal = self._at(self.sqrt_alpha_bar, t_next, x_t) - along * self._at(self.sqrt_alpha_bar, t, x_t)
        return (x_next - along * x_t) / signal

    @staticmethod
    def _at(table: Array, t: Step, like: Array) -> Array:
        """`table` at step(s) t, shaped to broadcast over `like` (one value per plan of a batch)."""
        return table[t].reshape(tuple(np.shape(t)) + (1,) * (np.ndim(like) - np.ndim(t)))
