"""Progressive distillation (Salimans & Ho, 2022) of the plan denoiser into one that samples in half
the DDIM steps (torch; training only), optionally with its classifier-free guidance distilled too
(Meng et al., 2023).

The student starts as the teacher and is trained on the student's DDIM schedule: for a student
step from t to t_next, the teacher takes two DDIM steps from the same noised plan, t -> t_mid ->
t_next (known entries clean, as the sampler keeps them), and the student's target is the x0 whose
single DDIM step from x_t lands where the teacher's two did. The student then samples in
`student_steps` what the teacher does in about twice as many. The condition is whatever the
training sample carries (the text, or zeros where it was dropped), so the student learns both the
conditional and the unconditional teacher.

Without guidance (1.0, the default) each teacher step is one call and the student is sampled with
its teacher's guidance. With `guidance` (plans without a goal) and `goal_guidance` (plans whose
last frame's root x, y is known, as the sampler picks the two) each teacher step is the guided
prediction x0_uncond + g (x0_cond - x0_uncond), so the student samples with guidance 1.0: one
network call per step where its teacher made two.
"""

from __future__ import annotations

import torch

from insactor.planners.ddim_torch import TorchDDIM
from insactor.planners.denoiser import Denoiser


class Distillation:
    """The teacher and the student's DDIM schedule: draws student steps and computes their targets.
    A student step runs from one visited step to the next; one from step 0 to the clean plan has no
    step between to split it at and is not trained, so a student needs a step that can be split."""

    def __init__(self, teacher: Denoiser, student: TorchDDIM, guidance: float = 1.0, goal_guidance: float = 1.0):
        split = student.timesteps > 0
        if not split.any():
            raise ValueError(f"a distilled student needs a step that starts after step 0, got steps {student.timesteps.tolist()}")
        self.teacher = teacher.eval().requires_grad_(False)
        self.scheduler = student
        self.starts = torch.from_numpy(student.timesteps[split]).to(student.device)
        self.ends = torch.from_numpy(student.next_timesteps[split]).to(student.device)
        self.guidance, self.goal_guidance = float(guidance), float(goal_guidance)

    def draw_steps(self, generator: torch.Generator, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(t, t_next) of `batch` student steps drawn uniformly from the student's schedule."""
        k = torch.randint(0, len(self.starts), (batch,), generator=generator).to(self.starts.device)
        return self.starts[k], self.ends[k]

    def teacher_x0(self, x_t: torch.Tensor, t: torch.Tensor, text: torch.Tensor, known: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The teacher's (guided) x0 prediction; plans with a goal get `goal_guidance`, the others `guidance`."""
        if self.guidance == 1.0 and self.goal_guidance == 1.0:
            return self.teacher(x_t, t, text, known, mask)
        pair = self.teacher(torch.cat([x_t, x_t]), torch.cat([t, t]), torch.cat([text, torch.zeros_like(text)]),
                            torch.cat([known, known]), torch.cat([mask, mask]))
        cond, uncond = pair.chunk(2)
        has_goal = mask[:, -1, 0] > 0
        g = torch.where(has_goal, self.goal_guidance, self.guidance).to(x_t.dtype)[:, None, None]
        return uncond + g * (cond - uncond)

    @torch.no_grad()
    def target(self, x_t: torch.Tensor, t: torch.Tensor, t_next: torch.Tensor, text: torch.Tensor,
               x0: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The student's x0 target for x_t at step t: two teacher DDIM steps to t_next, inverted into
        one (entries where `mask` is 1 are the known values of `x0`, kept clean and returned as such)."""
        mid = torch.div(t + t_next, 2, rounding_mode="floor")
        x = x_t
        for start, end in ((t, mid), (mid, t_next)):
            x0_hat = self.teacher_x0(x, start, text, x0, mask)
            x = mask * x0 + (1 - mask) * self.scheduler.step(x0_hat, start, x, end)
        return mask * x0 + (1 - mask) * self.scheduler.x0_reaching(x_t, x, t, t_next)
