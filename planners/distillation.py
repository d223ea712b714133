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

from insactor.planners.ddim_torch import TorchDDIM
from insactor.planners.denoiser import Denoiser


class Distillation:
    """The teacher and the student's DDIM schedule: draws student steps and computes their targets.
    A student step runs from one visited step to the next; the last, from step 0 to the clean plan,
    has no step between to split it at, so a student needs at least 2 steps."""

    def __init__(self, teacher: Denoiser, student: TorchDDIM):
        if len(student.timesteps) < 2:
            raise ValueError(f"a distilled student needs at least 2 DDIM steps, got {len(student.timesteps)}")
        self.teacher = teacher.eval().requires_grad_(False)
        self.scheduler = student
        self.starts = torch.from_numpy(student.timesteps[:-1]).to(student.device)
        self.ends = torch.from_numpy(student.next_timesteps[:-1]).to(student.device)

    def draw_steps(self, generator: torch.Generator, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(t, t_next) of `batch` student steps drawn uniformly from the student's schedule."""
        k = torch.randint(0, len(self.starts), (batch,), generator=generator).to(self.starts.device)
        return self.starts[k], self.ends[k]

    @torch.no_grad()
    def target(self, x_t: torch.Tensor, t: torch.Tensor, t_next: torch.Tensor, text: torch.Tensor,
               x0: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The student's x0 target for x_t at step t: two teacher DDIM steps to t_next, inverted into
        one (entries where `mask` is 1 are the known values of `x0`, kept clean and returned as such)."""
        mid = torch.div(t + t_next, 2, rounding_mode="floor")
        x = x_t
        for start, end in ((t, mid), (mid, t_next)):
            x0_hat = self.teacher(x, start, text, x0, mask)
            x = mask * x0 + (1 - mask) * self.scheduler.step(x0_hat, start, x, end)
        return mask * x0 + (1 - mask) * self.scheduler.x0_reaching(x_t, x, t, t_next)
