"""Configs of the planner's model and training run (torch-free, so the CLI can show defaults without torch)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from insactor.planners.corpus import CorpusConfig
from insactor.planners.schedule import Schedule

DENOISER_INPUTS = ("x_t", "t", "text", "known", "mask")
"""The exported denoiser's ONNX inputs, in order: noisy plan, step, text embedding, known values, their mask."""


@dataclass(frozen=True)
class DenoiserConfig:
    """Size of the denoiser. `feature_dim`, the length of one plan frame, is the robot's state size
    (StateLayout.dim); None takes it from the training corpus."""

    feature_dim: int | None = None
    plan_frames: int = 196
    patch_frames: int = 4
    width: int = 192
    layers: int = 4
    heads: int = 4
    text_dim: int = 256
    train_steps: int = 1000
    skip: bool = False

    @property
    def tokens(self) -> int:
        """Number of frame tokens (plan_frames / patch_frames)."""
        return self.plan_frames // self.patch_frames


@dataclass(frozen=True)
class TrainConfig:
    """One training run: data, model size, optimisation, outputs."""

    out_dir: Path
    checkpoint_dir: Path
    data: str = "deepmimic"
    steps: int = 12000
    batch_size: int = 32
    lr: float = 3e-4
    warmup_steps: int = 500
    weight_decay: float = 0.01
    cond_drop: float = 0.1
    velocity_weight: float = 1.0
    foot_contact_weight: float = 0.0
    ema_decay: float = 0.999
    checkpoint_every: int = 500
    max_minutes: float | None = None
    stop_at_step: int | None = None
    seed: int = 0
    threads: int = 1
    resume: bool = False
    init_from: Path | None = None
    distill_from: Path | None = None
    student_ddim_steps: int = 5
    distill_guidance: bool = False
    """The student also learns its teacher's classifier-free guidance (`planners.distillation`)."""
    max_history_frames: int = 49
    ddim_steps: int = 10
    guidance: float = 2.5
    waypoint_guidance: float | None = 1.0
    model: DenoiserConfig = field(default_factory=DenoiserConfig)
    corpus: CorpusConfig = field(default_factory=CorpusConfig)
    schedule: Schedule = field(default_factory=Schedule)
