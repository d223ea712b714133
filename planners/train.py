"""Training of the plan denoiser (torch): `insactor train planner`.

x0-prediction with the loss of the paper (eq. 3) plus `velocity_weight` times the same error on
frame-to-frame changes and `foot_contact_weight` times the same error on the world velocity of the
feet that stand in the reference (`planners.foot_contact_loss`), uniform diffusion steps,
known-entry masks drawn from the runtime's patterns (`planners.known_frames`; known entries of x_t are the clean values, as the sampler sets
them for such models), the text condition
dropped (set to zeros) for `cond_drop` of the samples (classifier-free guidance), an EMA of the
weights for export. With `distill_from` the run is a progressive distillation instead
(`planners.distillation`): diffusion steps come from the student's DDIM schedule and the target is
the teacher's two DDIM steps inverted into one; with `distill_guidance` the teacher's steps are its
guided predictions and the student is written with guidance 1.0 (one network call per step). Runs unchanged under `torchrun` (DistributedDataParallel: gloo on CPU,
nccl on GPU): every process draws its own batches, rank 0 writes checkpoints and the model.
Randomness is drawn from (seed, rank, step), so a resumed run continues exactly where it stopped.
"""

from __future__ import annotations

import copy
import datetime as dt
import os
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as tdist
from torch import nn

from insactor.distributed import setup_distributed, stop_all
from insactor.errors import UserError
from insactor.hashing import file_sha256
from insactor.planners import corpus as corpus_mod
from insactor.planners.config import TrainConfig
from insactor.planners.ddim_torch import TorchDDIM
from insactor.planners.denoiser import Denoiser, export_onnx, weights_from_onnx
from insactor.planners.distillation import Distillation
from insactor.planners.foot_contact_loss import FootContactLoss, reference_contacts
from insactor.planners.known_frames import training_masks
from insactor.planners.manifest import MANIFEST_NAME, ONNX_NAME, PlannerManifest, TrainingRecord, load_manifest, save_manifest
from insactor.planners.motion import humanoid_layout
from insactor.planners.text_encoder import ENCODER_ID, EMBED_DIM, TextEncoder

STD_FLOOR = 1e-2
CHECKPOINT_NAME = "checkpoint.pt"


def load_clips(data: str) -> tuple[dict[str, corpus_mod.ClipStates], dict[str, corpus_mod.CaptionSet] | None]:
    """Clips and captions of a data source: "deepmimic" (the 20 DeepMimic clips, captions.toml),
    "synthetic" (posed stand-ins), or "humanml3d:FOLDER" / "kit:FOLDER" (retargeted, their own texts)."""
    if data == "deepmimic":
        return corpus_mod.deepmimic_clips(), None
    if data == "synthetic":
        from insactor.planners.synthetic import synthetic_clips

        return synthetic_clips(), None
    kind, _, folder = data.partition(":")
    if kind in ("humanml3d", "kit") and folder:
        from insactor.planners.humanml3d import caption_sets, import_dataset

        imported = import_dataset(Path(folder), kind)
        return {n: c.clip for n, c in imported.items()}, caption_sets(imported)
    raise UserError(f"--data must be deepmimic, synthetic, humanml3d:FOLDER or kit:FOLDER, got {data!r}")


class _Progress:
    """A one-line progress bar on stderr (a new line every 5% when stderr is not a terminal)."""

    def __init__(self, total: int, start: int):
        self.total, self.start, self.t0 = total, start, time.monotonic()
        self.tty = sys.stderr.isatty()
        self.last_print = 0.0
        self.last_pct = -1

    def update(self, step: int, loss: float) -> None:
        now = time.monotonic()
        pct = int(100 * step / self.total)
        if self.tty and now - self.last_print < 0.5 and step < self.total:
            return
        if not self.tty and pct // 5 == self.last_pct // 5 and step < self.total:
            return
        self.last_print, self.last_pct = now, pct
        rate = (step - self.start) / max(now - self.t0, 1e-9)
        eta = (self.total - step) / rate if rate > 0 else float("inf")
        bar = "#" * (pct // 4) + "." * (25 - pct // 4)
        line = f"train planner [{bar}] {step}/{self.total} loss {loss:.4f} {rate:.1f} it/s eta {eta / 60:.1f} min"
        sys.stderr.write(("\r" + line) if self.tty else line + "\n")
        if self.tty and step >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _lr_at(cfg: TrainConfig, step: int) -> float:
    """Linear warm-up, then cosine decay to 10%."""
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    frac = (step - cfg.warmup_steps) / max(cfg.steps - cfg.warmup_steps, 1)
    return cfg.lr * (0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * min(frac, 1.0))))


def _save_checkpoint(path: Path, payload: dict) -> None:
    """Write atomically, so an interrupted save never leaves a broken checkpoint."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def _checkpoint(model: nn.Module, ema: nn.Module, opt: torch.optim.Optimizer, step: int, seconds: float, corpus_hash: str, cfg: TrainConfig, loss: float) -> dict:
    """Everything a resumed run needs."""
    return {
        "model": model.state_dict(),
        "ema": ema.state_dict(),
        "opt": opt.state_dict(),
        "step": step,
        "seconds": seconds,
        "corpus_hash": corpus_hash,
        "model_config": asdict(cfg.model),
        "loss": loss,
    }


def ckpt_path_of(cfg: TrainConfig) -> Path:
    """Where the run's checkpoint lives."""
    return cfg.checkpoint_dir / CHECKPOINT_NAME


def frame_difference_loss(x0_hat: torch.Tensor, x0: torch.Tensor) -> torch.Tensor:
    """Mean squared error of frame-to-frame changes (B, L, F): penalises jitter that a per-frame loss allows."""
    return torch.mean(((x0_hat[:, 1:] - x0_hat[:, :-1]) - (x0[:, 1:] - x0[:, :-1])) ** 2)


def init_weights(model: Denoiser, path: Path) -> None:
    """Load a checkpoint's EMA weights, or the weights of an exported `planner.onnx`, into `model`."""
    if path.suffix == ".onnx":
        try:
            state = weights_from_onnx(str(path))
        except Exception as exc:  # onnx raises its own error types for unreadable files
            raise UserError(f"--init-from {path}: not a planner ONNX file ({exc})") from None
    else:
        try:
            ckpt = torch.load(path, map_location="cpu", weights_only=False)
            state = dict(ckpt["ema"])
        except (OSError, KeyError, RuntimeError, ValueError) as exc:
            raise UserError(f"--init-from {path}: not a planner checkpoint ({exc})") from None
    if "inp.weight" not in state:
        raise UserError(f"--init-from {path}: no planner input layer (inp.weight) in it; not a planner's weights")
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise UserError(f"--init-from {path}: the checkpoint's model does not fit this one ({str(exc).splitlines()[0]})") from None


def exported_normalisation(onnx_path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The feature mean and std of an exported planner (its manifest beside the ONNX file): a
    student distilled from it must see plans normalised as its teacher does."""
    manifest = load_manifest(onnx_path.parent / MANIFEST_NAME, check_onnx=False)
    return np.array(manifest.feature_mean), np.array(manifest.feature_std)


def teacher_guidance(cfg: TrainConfig) -> tuple[float, float]:
    """The guidance of plans without and with a goal that a teacher is sampled with: its manifest's
    for an exported teacher, the run's `guidance` and `waypoint_guidance` for a checkpoint."""
    if cfg.distill_from is not None and cfg.distill_from.suffix == ".onnx":
        manifest = load_manifest(cfg.distill_from.parent / MANIFEST_NAME, check_onnx=False)
        return manifest.guidance, manifest.goal_guidance
    return cfg.guidance, cfg.guidance if cfg.waypoint_guidance is None else cfg.waypoint_guidance


def train(cfg: TrainConfig, command: str) -> Path | None:
    """Train, checkpoint, export ONNX + manifest into cfg.out_dir; returns the manifest path (None on ranks > 0)."""
    torch.set_num_threads(cfg.threads)
    dist = setup_distributed()
    layout = humanoid_layout()
    clips, captions = load_clips(cfg.data)
    corpus = corpus_mod.build_corpus(clips, layout, cfg.corpus, captions=captions)
    if cfg.model.feature_dim is None:
        cfg = replace(cfg, model=replace(cfg.model, feature_dim=layout.dim))
    if cfg.model.plan_frames != cfg.corpus.plan_frames or cfg.model.feature_dim != layout.dim:
        raise UserError("model plan_frames/feature_dim must match the corpus")
    windows = corpus.windows.astype(np.float64)
    mean = windows.mean(axis=(0, 1))
    std = np.maximum(windows.std(axis=(0, 1)), STD_FLOOR)
    if cfg.distill_from is not None and cfg.distill_from.suffix == ".onnx":
        mean, std = exported_normalisation(cfg.distill_from)
    data = torch.tensor((windows - mean) / std, dtype=torch.float32)
    caption_texts = corpus.caption_list()
    caption_index = {c: i for i, c in enumerate(caption_texts)}
    embeddings = torch.tensor(TextEncoder().encode_many(caption_texts))
    window_captions = [np.array([caption_index[c] for c in caps]) for caps in corpus.captions]
    weights = corpus.sampling_weights()
    foot_loss = FootContactLoss(layout, corpus_mod.PLAN_FPS, mean, std) if cfg.foot_contact_weight > 0 else None
    if foot_loss is not None:
        down, lowest = (torch.from_numpy(a) for a in reference_contacts(corpus.windows, layout))
    noising = TorchDDIM(cfg.schedule, cfg.ddim_steps, dist.device)

    torch.manual_seed(cfg.seed)
    model = Denoiser(cfg.model, cfg.schedule)
    if cfg.init_from is not None and not (cfg.resume and ckpt_path_of(cfg).is_file()):
        init_weights(model, cfg.init_from)
    model = model.to(dist.device)
    distillation = None
    if cfg.distill_from is not None:
        teacher = Denoiser(cfg.model, cfg.schedule)
        init_weights(teacher, cfg.distill_from)
        guidance = teacher_guidance(cfg) if cfg.distill_guidance else (1.0, 1.0)
        distillation = Distillation(teacher.to(dist.device), TorchDDIM(cfg.schedule, cfg.student_ddim_steps, dist.device), *guidance)
    ema = copy.deepcopy(model).requires_grad_(False)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ckpt_path = ckpt_path_of(cfg)
    step, seconds = 0, 0.0
    if cfg.resume and ckpt_path.is_file():
        ckpt = torch.load(ckpt_path, map_location=dist.device, weights_only=False)
        if ckpt["corpus_hash"] != corpus.hash:
            raise UserError(f"{ckpt_path}: corpus_hash: checkpoint was trained on {ckpt['corpus_hash']}, the corpus is now {corpus.hash}")
        if ckpt["model_config"] != asdict(cfg.model):
            raise UserError(f"{ckpt_path}: model_config: checkpoint has {ckpt['model_config']}, asked for {asdict(cfg.model)}")
        model.load_state_dict(ckpt["model"])
        ema.load_state_dict(ckpt["ema"])
        opt.load_state_dict(ckpt["opt"])
        step, seconds = int(ckpt["step"]), float(ckpt["seconds"])
    net: nn.Module = model
    if dist.world_size > 1:
        net = nn.parallel.DistributedDataParallel(model, device_ids=[dist.device.index] if dist.device.type == "cuda" else None)

    progress = _Progress(cfg.steps, step) if dist.rank == 0 else None
    t0 = time.monotonic()
    loss_value = float("nan")
    deadline = None if cfg.max_minutes is None else t0 + 60.0 * cfg.max_minutes
    while step < cfg.steps:
        if cfg.stop_at_step is not None and step >= cfg.stop_at_step:
            break
        if deadline is not None and stop_all(dist, time.monotonic() > deadline):
            break
        rng = np.random.default_rng([cfg.seed, dist.rank, step])
        gen = torch.Generator().manual_seed(int(rng.integers(2**62)))
        idx = rng.choice(len(data), size=cfg.batch_size, p=weights)
        cap = np.array([rng.choice(window_captions[i]) for i in idx])
        x0 = data[idx].to(dist.device)
        text = embeddings[cap].clone()
        text[torch.from_numpy(rng.random(cfg.batch_size) < cfg.cond_drop)] = 0.0
        if distillation is not None:
            t, t_next = distillation.draw_steps(gen, cfg.batch_size)
        else:
            t = torch.randint(0, cfg.schedule.train_steps, (cfg.batch_size,), generator=gen).to(dist.device)
        noise = torch.randn(x0.shape, generator=gen).to(dist.device)
        x_t = noising.add_noise(x0, noise, t)
        for group in opt.param_groups:
            group["lr"] = _lr_at(cfg, step)
        history = min(cfg.max_history_frames, cfg.model.plan_frames // 4)
        mask = torch.from_numpy(training_masks(rng, cfg.batch_size, cfg.model.plan_frames, cfg.model.feature_dim, history))
        mask = mask.to(dist.device, torch.float32)
        x_t = mask * x0 + (1 - mask) * x_t
        x0_hat = net(x_t, t, text.to(dist.device), x0, mask)
        target = x0
        if distillation is not None:
            target = distillation.target(x_t, t, t_next, text.to(dist.device), x0, mask)
        loss = torch.mean((x0_hat - target) ** 2) + cfg.velocity_weight * frame_difference_loss(x0_hat, target)
        if foot_loss is not None:
            loss = loss + cfg.foot_contact_weight * foot_loss(x0_hat, x0, down[idx].to(dist.device), lowest[idx].to(dist.device))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        with torch.no_grad():
            for pe, pm in zip(ema.parameters(), model.parameters()):
                pe.lerp_(pm, 1.0 - cfg.ema_decay)
        step += 1
        loss_value = float(loss.detach())
        if progress is not None:
            progress.update(step, loss_value)
        if dist.rank == 0 and (step % cfg.checkpoint_every == 0 or step == cfg.steps):
            _save_checkpoint(ckpt_path, _checkpoint(model, ema, opt, step, seconds + time.monotonic() - t0, corpus.hash, cfg, loss_value))
    seconds += time.monotonic() - t0
    if dist.rank == 0 and step % cfg.checkpoint_every:
        _save_checkpoint(ckpt_path, _checkpoint(model, ema, opt, step, seconds, corpus.hash, cfg, loss_value))
    if dist.world_size > 1:
        tdist.barrier()
    if dist.rank != 0:
        tdist.destroy_process_group()
        return None
    cfg.out_dir.mkdir(parents=True, exist_ok=True)
    onnx_path = cfg.out_dir / ONNX_NAME
    guided_student = distillation is not None and cfg.distill_guidance
    export_onnx(copy.deepcopy(ema).cpu(), str(onnx_path))
    manifest = PlannerManifest(
        onnx_file=ONNX_NAME,
        onnx_sha256=file_sha256(onnx_path),
        state_dim=layout.dim,
        body_names=layout.body_names,
        fps=corpus_mod.PLAN_FPS,
        plan_frames=cfg.model.plan_frames,
        feature_mean=tuple(float(v) for v in mean),
        feature_std=tuple(float(v) for v in std),
        text_encoder=ENCODER_ID,
        text_dim=EMBED_DIM,
        diffusion=cfg.schedule,
        prediction="x0",
        ddim_steps=cfg.student_ddim_steps if distillation is not None else cfg.ddim_steps,
        guidance=1.0 if guided_student else cfg.guidance,
        waypoint_guidance=1.0 if guided_student else cfg.waypoint_guidance,
        corpus_hash=corpus.hash,
        vocabulary=tuple(sorted(corpus.vocabulary)),
        training=TrainingRecord(
            command=command,
            steps=step,
            seconds=round(seconds, 1),
            world_size=dist.world_size,
            finished_utc=dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        ),
    )
    manifest_path = cfg.out_dir / MANIFEST_NAME
    save_manifest(manifest, manifest_path)
    if dist.world_size > 1:
        tdist.destroy_process_group()
    return manifest_path
