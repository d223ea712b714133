"""The settings of a skill training run (torch-free, so the command line can show its defaults)."""

from __future__ import annotations

from dataclasses import dataclass, field

UPRIGHT_CLIPS = (
    "humanoid3d_walk", "humanoid3d_run", "humanoid3d_jump", "humanoid3d_kick", "humanoid3d_punch",
    "humanoid3d_spin", "humanoid3d_dance_a", "humanoid3d_dance_b", "walker_0walk_forward",
    "walker_turn_left0", "walker_turn_left1", "walker_turn_right0", "walker_turn_right1",
)
"""Clips whose character stays on its feet: the default training set (no flips, rolls, get-ups)."""
OBSERVATIONS = ("true", "estimated")
"""The values of `SkillTrainConfig.observe`."""


@dataclass(frozen=True)
class SkillTrainConfig:
    """Everything that defines a skill training run."""

    clips: tuple[str, ...] = UPRIGHT_CLIPS
    plans: int = 0
    plan_root: str = "feet"
    """How the training plans' root path is rebuilt: "feet" (the sampler's default) or "velocity"
    (`SamplerConfig(root_from_feet=False)`)."""
    errands: int = 0
    variant: str = "full"
    kl_weight: float = 0.01
    latent_dim: int = 32
    rounds: int = 12
    worlds: int = 16
    ticks_per_round: int = 600
    replay_size: int = 300_000
    wm_steps: int = 800
    wm_batch: int = 512
    wm_horizon: int = 8
    policy_steps: int = 300
    warm_start_steps: int = 600
    policy_batch: int = 256
    policy_horizon: int = 16
    lr: float = 3e-4
    noise_rad: float = 0.1
    standing_start_share: float = 0.0
    """The share of collection episodes on a plan or an errand that start on its first frame,
    standing, where the node's first plan starts (the rest start on a frame drawn uniformly; a world
    that falls is put back on the reference where it fell, so without such starts a plan's first
    frames are the least visited)."""
    reset_error_m: float = 0.4
    """A collection world whose bodies stray this far from the reference on average is reset (the
    character's metres; times `sim.standing.size_scale` for another robot)."""
    rate_limit: bool = True
    """Train under the robot config's target rate limit (controller.target_rate_limit)."""
    observe: str = "true"
    """What the policy is given of the robot's state: "true" (the simulator's) or "estimated" (the
    state estimator on what the robot config's sensors read; controller/training/observation.py)."""
    seed: int = 0
    threads: int = 1
    """torch threads of each process for the world-model and skill updates."""
    collect_workers: int = 1
    """Processes that step each torchrun process's share of the worlds (1: the process itself).
    Only speed: the transitions are the same for any number (controller.training.collect)."""
    bf16: bool = True
    """bfloat16 autocast where the CPU multiplies bfloat16 in hardware (float32 elsewhere)."""
    loss_weights: dict = field(default_factory=lambda: {"pos": 1.0, "rot": 0.25, "hinge": 0.1, "vel": 0.01})
