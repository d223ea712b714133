"""Shared fixtures: a tiny planner trained in seconds on synthetic posed clips, exported as a real ONNX file."""

from __future__ import annotations

from pathlib import Path

import pytest

from insactor.planners.config import DenoiserConfig, TrainConfig
from insactor.planners.corpus import CorpusConfig

TINY_FRAMES = 32


def tiny_config(tmp: Path, steps: int = 30, resume: bool = False, stop_at_step: int | None = None) -> TrainConfig:
    """A 1-layer, width-32 denoiser over 32-frame plans of the synthetic clips."""
    return TrainConfig(
        out_dir=tmp / "model",
        checkpoint_dir=tmp / "ckpt",
        data="synthetic",
        steps=steps,
        batch_size=8,
        warmup_steps=5,
        checkpoint_every=10,
        resume=resume,
        stop_at_step=stop_at_step,
        model=DenoiserConfig(feature_dim=176, plan_frames=TINY_FRAMES, width=32, layers=1, heads=2),
        corpus=CorpusConfig(plan_frames=TINY_FRAMES, chain_count=8, speed_factors=(1.0,)),
    )


@pytest.fixture(name="tiny_config")
def tiny_config_fixture():
    """The tiny training config as a function of (folder, steps, resume)."""
    return tiny_config


@pytest.fixture(scope="session")
def tiny_model(tmp_path_factory) -> Path:
    """Manifest path of a tiny trained planner (trained once per test session)."""
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    from insactor.planners.train import train

    return train(tiny_config(tmp_path_factory.mktemp("tiny")), command="pytest tiny model")
