"""Networks of the skill route: a learned world model of MuJoCo and the paper's skill CVAE."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from insactor.controller.skill_features import FeatureSizes
from insactor.controller.training.torch_kinematics import HumanoidFK, heading_frame_bodies


def cpu_has_bf16_matmul(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """Whether the CPU multiplies bfloat16 in hardware (AVX512-BF16 or AMX). Elsewhere torch emulates
    it, far slower than float32, so training autocasts to bfloat16 only where this holds."""
    try:
        flags = set(cpuinfo.read_text().split())
    except OSError:
        return False
    return bool(flags & {"avx512_bf16", "amx_bf16"})


class MixedPrecision:
    """Runs a block in bfloat16 autocast on the CPU when enabled (about 2x faster training on a CPU
    with bfloat16 matmul, `cpu_has_bf16_matmul`); export and tests leave it off."""

    enabled = False

    @classmethod
    def context(cls):
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=cls.enabled)


def mlp(sizes: list[int]) -> nn.Sequential:
    """Fully connected layers with ELU between them."""
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ELU()]
    return nn.Sequential(*layers[:-1])


class Normalizer(nn.Module):
    """Fixed feature scaling (mean, std) fitted on data; saved with the model."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("std", torch.ones(dim))

    def fit(self, x: torch.Tensor) -> None:
        self.mean.copy_(x.mean(0))
        self.std.copy_(x.std(0).clamp_min(1e-3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std

    def inverse(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.std + self.mean


class WorldModel(nn.Module):
    """Predicts the next qstate and the root's planar motion (dx, dy in the heading frame, dyaw)
    after one control tick with PD targets, from the qstate, body positions and target offsets."""

    def __init__(self, fk: HumanoidFK, hidden: int = 512, layers: int = 3):
        super().__init__()
        self.fk = fk
        self.sizes = fk.sizes
        in_dim = self.sizes.current + self.sizes.n_hinges
        out_dim = self.sizes.qstate + 3
        self.inp = Normalizer(in_dim)
        self.out = Normalizer(out_dim)
        self.net = mlp([in_dim] + [hidden] * layers + [out_dim])

    def inputs(self, qstate: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        body_pos, _ = heading_frame_bodies(self.fk, qstate)
        hinges = qstate[..., self.sizes.qstate_hinges]
        return torch.cat([qstate, body_pos.flatten(-2), targets - hinges], -1)

    def forward(self, qstate: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """Normalised prediction of (delta qstate, dx, dy, dyaw)."""
        x = self.inp(self.inputs(qstate, targets))
        with MixedPrecision.context():
            return self.net(x).float()

    def step(self, qstate: torch.Tensor, xy: torch.Tensor, yaw: torch.Tensor, targets: torch.Tensor):
        """One predicted tick: (qstate, root xy, yaw) -> the same after applying `targets`."""
        delta = self.out.inverse(self.forward(qstate, targets))
        n = self.sizes.qstate
        nxt = qstate + delta[..., :n]
        tilt = nxt[..., 0:4] / nxt[..., 0:4].norm(dim=-1, keepdim=True)
        nxt = torch.cat([tilt, nxt[..., 4:]], -1)
        dx, dy, dyaw = delta[..., n], delta[..., n + 1], delta[..., n + 2]
        c, s = torch.cos(yaw), torch.sin(yaw)
        xy = xy + torch.stack([c * dx - s * dy, s * dx + c * dy], -1)
        return nxt, xy, yaw + dyaw


@dataclass(frozen=True)
class SkillNetConfig:
    """Sizes of the skill CVAE and its variant (`full`: latent skills; `no-latent`: DReCon-like)."""

    latent_dim: int = 32
    encoder_hidden: int = 256
    decoder_hidden: int = 256
    decoder_layers: int = 3
    variant: str = "full"


class SkillCVAE(nn.Module):
    """Encoder q(z | measured state, next planned state) and decoder p(a | measured state, z).

    The decoder's output is added to the measured hinge angles and squashed into the joint ranges
    (`lo_rad`, `hi_rad`) to give PD targets (rad). The squashing is smooth (tanh), so training sees
    the same in-range targets that the sim applies, with gradients; unbounded targets outside the
    ranges are clipped by the sim, where the world model, never trained on them, extrapolates and
    a policy can learn to exploit its errors. The `no-latent` variant feeds the target features
    straight to the decoder (lambda = 0). `sizes`: the robot's feature sizes (its joint count is
    the length of the ranges)."""

    def __init__(self, config: SkillNetConfig, lo_rad: torch.Tensor, hi_rad: torch.Tensor, sizes: FeatureSizes):
        super().__init__()
        self.config = config
        self.sizes = sizes
        self.register_buffer("range_mid", (hi_rad + lo_rad) / 2)
        self.register_buffer("range_half", (hi_rad - lo_rad) / 2)
        self.cur_norm = Normalizer(sizes.current)
        self.tgt_norm = Normalizer(sizes.target)
        h = config.encoder_hidden
        if config.variant == "full":
            self.encoder = mlp([sizes.current + sizes.target, h, h, 2 * config.latent_dim])
            dec_in = sizes.current + config.latent_dim
        elif config.variant == "no-latent":
            self.encoder = None
            dec_in = sizes.current + sizes.target
        else:
            raise ValueError(f"unknown variant {config.variant!r}")
        self.decoder = mlp([dec_in] + [config.decoder_hidden] * config.decoder_layers + [sizes.n_hinges])
        last = self.decoder[-1]
        nn.init.zeros_(last.bias)
        last.weight.data.mul_(0.1)

    def encode(self, cur: torch.Tensor, tgt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mean and log-variance of the latent skill."""
        x = torch.cat([self.cur_norm(cur), self.tgt_norm(tgt)], -1)
        with MixedPrecision.context():
            out = self.encoder(x).float()
        mu, logvar = out.chunk(2, -1)
        return mu, logvar.clamp(-10.0, 4.0)

    def forward(self, cur: torch.Tensor, tgt: torch.Tensor, sample: bool = True) -> tuple[torch.Tensor, torch.Tensor]:
        """PD targets (rad) and the KL divergence of q(z | s, s') from N(0, I) (0 for no-latent)."""
        if self.encoder is None:
            return self.targets(cur, torch.cat([self.cur_norm(cur), self.tgt_norm(tgt)], -1)), torch.zeros(cur.shape[:-1])
        mu, logvar = self.encode(cur, tgt)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar) if sample else mu
        kl = 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1)
        return self.targets(cur, torch.cat([self.cur_norm(cur), z], -1)), kl

    def targets(self, cur: torch.Tensor, decoder_in: torch.Tensor) -> torch.Tensor:
        """PD targets (rad) inside the joint ranges: measured hinges plus the decoder's offsets, squashed."""
        with MixedPrecision.context():
            offsets = self.decoder(decoder_in).float()
        raw = cur[..., self.sizes.qstate_hinges] + offsets
        return self.range_mid + self.range_half * torch.tanh((raw - self.range_mid) / self.range_half)


class ExportedPolicy(nn.Module):
    """The run-time graph: (current features, target features) -> (PD targets rad, latent mean)."""

    def __init__(self, skill: SkillCVAE):
        super().__init__()
        self.skill = skill

    def forward(self, cur: torch.Tensor, tgt: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.skill.encoder is None:
            targets, _ = self.skill(cur, tgt, sample=False)
            return targets, torch.zeros(cur.shape[:-1] + (1,))
        mu, _ = self.skill.encode(cur, tgt)
        return self.skill.targets(cur, torch.cat([self.skill.cur_norm(cur), mu], -1)), mu
