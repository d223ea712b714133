"""Progressive distillation (Salimans & Ho, 2022) of the plan denoiser into one that samples in half
the DDIM steps (torch; training only).

The student starts as the teacher and is trained on the student's DDIM schedule: for a student
step from t to t_next, the teacher takes two DDIM steps from the same noised plan, t -> t_mid ->
t_next (known entries clean, as the sampler keeps them), and the student's target is the x0 whose
single DDIM step from x_t lands where the teacher's two did. The student then samples in
`student_steps` what the teacher does in about twice as many. The condition is whatever the
training sample carries (the text, or zeros where it was dropped), so the student learns both the
conditional and the unconditional teacher and guidance still works on it at run time.
"""

from __future__ import annotations

import torch

from insactor.planners.denoiser import Denoiser
from insactor.planners.schedule import Schedule


def ddim_step(x_t: torch.Tensor, x0: torch.Tensor, ab_t: torch.Tensor, ab_next: torch.Tensor) -> torch.Tensor:
    """The deterministic DDIM step (eta = 0) from x_t with predicted x0 to the step whose signal
    fraction is `ab_next` (alpha_bar values broadcast over the plan)."""
    eps = (x_t - ab_t.sqrt() * x0) / (1 - ab_t).sqrt()
    return ab_next.sqrt() * x0 + (1 - ab_next).sqrt() * eps


def x0_reaching(x_t: torch.Tensor, x_next: torch.Tensor, ab_t: torch.Tensor, ab_next: torch.Tensor) -> torch.Tensor:
    """The x0 whose DDIM step from x_t lands on x_next (the inverse of `ddim_step` in x0)."""
    along = (1 - ab_next).sqrt() / (1 - ab_t).sqrt()
    return (x_next - along * x_t) / (ab_next.sqrt() - along * ab_t.sqrt())


class Distillation:
    """The teacher and the student's schedule: draws student steps and computes their targets."""

    def __init__(self, teacher: Denoiser, schedule: Schedule, student_steps: int):
        if student_steps < 2:
            raise ValueError(f"a distilled student needs at least 2 DDIM steps, got {student_steps}")
        self.teacher = teacher.eval().requires_grad_(False)
        self.alpha_bar = torch.tensor(schedule.alpha_bar, dtype=torch.float32)
        visits = torch.from_numpy(schedule.ddim_timesteps(student_steps).copy())
        self.starts, self.ends = visits[:-1], visits[1:]

    def draw_steps(self, generator: torch.Generator, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(t, t_next) of `batch` student steps drawn uniformly from the student's schedule."""
        k = torch.randint(0, len(self.starts), (batch,), generator=generator)
        return self.starts[k], self.ends[k]

    @torch.no_grad()
    def target(self, x_t: torch.Tensor, t: torch.Tensor, t_next: torch.Tensor, text: torch.Tensor,
               x0: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        """The student's x0 target for x_t at step t: two teacher DDIM steps to t_next, inverted into
        one (entries where `mask` is 1 are the known values of `x0`, kept clean and returned as such)."""
        mid = torch.div(t + t_next, 2, rounding_mode="floor")
        x = x_t
        for start, end in ((t, mid), (mid, t_next)):
            x0_hat = self.teacher(x, start, text, x0, mask) if mask is not None else self.teacher(x, start, text)
            x = ddim_step(x, x0_hat, self._ab(start), self._ab(end))
            if mask is not None:
                x = mask * x0 + (1 - mask) * x
        reached = x0_reaching(x_t, x, self._ab(t), self._ab(t_next))
        return reached if mask is None else mask * x0 + (1 - mask) * reached

    def _ab(self, t: torch.Tensor) -> torch.Tensor:
        return self.alpha_bar.to(t.device)[t][:, None, None]
