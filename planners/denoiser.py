"""The plan denoiser (torch; training and export only, never imported at run time).

A transformer over the plan frames: the (normalised) frames are grouped into patches of
`patch_frames` consecutive frames, each patch is one token; a condition token made of the
diffusion step (sinusoidal + MLP) and the text embedding (linear) is prepended; the output is the
clean plan x0 (x0-prediction). Attention is written out with matmul/softmax so that the legacy
ONNX exporter (dynamo=False) handles it. A zero text vector is the unconditional input
(classifier-free guidance; training drops the text for `cond_drop` of the samples).

Each frame also carries the known entries (values where known,
zero elsewhere) and their 0/1 mask, so the network is told what the plan must pass through
(`planners.known_frames`) instead of only seeing it as noised entries of x_t; and the last frame's
known root x, y (the goal) with its mask also goes into the condition token, which every frame
attends to: in the per-frame inputs alone the goal is two numbers among plan_frames x feature_dim.

By default the network's output is the clean plan itself, x0 = F(x_t, t, text), as in MDM. With
`skip` it is x0 = sqrt(alpha_bar_t) x_t + sqrt(1 - alpha_bar_t) F(x_t, t, text), the best linear
estimate plus a learnt correction: an under-trained network in that form passes the last DDIM
step's noise into the plan (frame-to-frame jitter of metres), while direct x0 output regresses to
smooth averages instead.
"""

from __future__ import annotations

import math
import torch
from torch import nn

from insactor.planners.config import DENOISER_INPUTS, DenoiserConfig
from insactor.planners.schedule import Schedule


class _Block(nn.Module):
    """Pre-norm transformer block: self-attention then MLP."""

    def __init__(self, width: int, heads: int):
        super().__init__()
        self.heads = heads
        self.head_dim = width // heads
        self.scale = 1.0 / math.sqrt(self.head_dim)
        self.norm1 = nn.LayerNorm(width)
        self.qkv = nn.Linear(width, 3 * width)
        self.proj = nn.Linear(width, width)
        self.norm2 = nn.LayerNorm(width)
        self.mlp = nn.Sequential(nn.Linear(width, 4 * width), nn.GELU(), nn.Linear(4 * width, width))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, c = x.shape
        q, k, v = self.qkv(self.norm1(x)).reshape(b, n, 3, self.heads, self.head_dim).permute(2, 0, 3, 1, 4).unbind(0)
        att = torch.softmax((q @ k.transpose(-1, -2)) * self.scale, dim=-1)
        x = x + self.proj((att @ v).transpose(1, 2).reshape(b, n, c))
        return x + self.mlp(self.norm2(x))


class Denoiser(nn.Module):
    """x0 = f(x_t, t, text): (B, L, F) noisy plan, (B,) step, (B, text_dim) embedding -> (B, L, F)."""

    def __init__(self, cfg: DenoiserConfig, schedule: Schedule = Schedule()):
        super().__init__()
        if cfg.plan_frames % cfg.patch_frames:
            raise ValueError(f"plan_frames {cfg.plan_frames} is not a multiple of patch_frames {cfg.patch_frames}")
        self.cfg = cfg
        patch = cfg.patch_frames * cfg.feature_dim
        self.inp = nn.Linear(patch * 3, cfg.width)
        self.pos = nn.Parameter(torch.randn(1, cfg.tokens + 1, cfg.width) * 0.02)
        self.time_mlp = nn.Sequential(nn.Linear(cfg.width, cfg.width), nn.SiLU(), nn.Linear(cfg.width, cfg.width))
        self.text = nn.Linear(cfg.text_dim, cfg.width)
        self.goal = nn.Sequential(nn.Linear(4, cfg.width), nn.SiLU(), nn.Linear(cfg.width, cfg.width))
        self.blocks = nn.ModuleList(_Block(cfg.width, cfg.heads) for _ in range(cfg.layers))
        self.norm = nn.LayerNorm(cfg.width)
        self.out = nn.Linear(cfg.width, patch)
        half = cfg.width // 2
        self.register_buffer("freqs", torch.exp(-math.log(10000.0) * torch.arange(half) / half), persistent=False)
        alpha_bar = torch.tensor(schedule.alpha_bar, dtype=torch.float32)
        skip = alpha_bar.sqrt() if cfg.skip else torch.zeros_like(alpha_bar)
        out_scale = (1.0 - alpha_bar).sqrt() if cfg.skip else torch.ones_like(alpha_bar)
        self.register_buffer("skip", skip, persistent=False)
        self.register_buffer("out_scale", out_scale, persistent=False)

    def forward(
        self, x_t: torch.Tensor, t: torch.Tensor, text: torch.Tensor, known: torch.Tensor, mask: torch.Tensor
    ) -> torch.Tensor:
        b = x_t.shape[0]
        cfg = self.cfg
        frames = torch.cat([x_t, known * mask, mask], dim=-1)
        tokens = self.inp(frames.reshape(b, cfg.tokens, -1))
        angle = t.to(x_t.dtype)[:, None] * self.freqs[None, :]
        cond = self.time_mlp(torch.cat([torch.sin(angle), torch.cos(angle)], dim=-1)) + self.text(text)
        cond = cond + self.goal(torch.cat([known[:, -1, :2] * mask[:, -1, :2], mask[:, -1, :2]], dim=-1))
        h = torch.cat([cond[:, None, :], tokens], dim=1) + self.pos
        for block in self.blocks:
            h = block(h)
        correction = self.out(self.norm(h[:, 1:])).reshape(b, cfg.plan_frames, cfg.feature_dim)
        return self.skip[t][:, None, None] * x_t + self.out_scale[t][:, None, None] * correction


def export_onnx(model: Denoiser, path: str) -> None:
    """Write the denoiser as ONNX (opset 17, legacy exporter), batch size dynamic; inputs x_t, t,
    text, known and mask, output x0."""
    cfg = model.cfg
    model = model.eval()
    x = torch.zeros(2, cfg.plan_frames, cfg.feature_dim)
    t = torch.zeros(2, dtype=torch.int64)
    text = torch.zeros(2, cfg.text_dim)
    args, names = (x, t, text, torch.zeros_like(x), torch.zeros_like(x)), list(DENOISER_INPUTS)
    with torch.no_grad():
        torch.onnx.export(
            model,
            args,
            path,
            input_names=names,
            output_names=["x0"],
            dynamic_axes={**{n: {0: "batch"} for n in names}, "x0": {0: "batch"}},
            opset_version=17,
            dynamo=False,
        )


def weights_from_onnx(path: str) -> dict[str, torch.Tensor]:
    """The state dict of a denoiser exported by `export_onnx`, read back from the ONNX file: named
    initializers are the parameters; a linear layer's weight, which the exporter stores transposed
    under an anonymous name, is the initializer its MatMul node (named after the module) multiplies by."""
    import onnx
    from onnx import numpy_helper

    graph = onnx.load(path).graph
    if any(node.op_type == "MatMulInteger" for node in graph.node):
        raise ValueError("its weights are quantized (an `insactor quantize planner` copy); start from the float32 model it came from")
    values = {init.name: numpy_helper.to_array(init) for init in graph.initializer}
    state = {name: torch.from_numpy(v.copy()) for name, v in values.items() if not name.startswith("onnx::")}
    for node in graph.node:
        anonymous = [x for x in node.input if x.startswith("onnx::") and x in values]
        if node.op_type == "MatMul" and anonymous:
            state[_module_of(node.name) + ".weight"] = torch.from_numpy(values[anonymous[0]].T.copy())
    return state


def _module_of(node_name: str) -> str:
    """Dotted module name of an exported node: "/blocks.0/mlp/mlp.0/MatMul" -> "blocks.0.mlp.0"."""
    scopes = node_name.strip("/").split("/")[:-1]
    name, last = scopes[0], scopes[0]
    for scope in scopes[1:]:
        name += "." + (scope[len(last) + 1 :] if scope.startswith(last + ".") else scope)
        last = scope
    return name
