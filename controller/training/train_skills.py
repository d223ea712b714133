"""Training of the skill CVAE through a learned world model of MuJoCo (SuperTrack / ControlVAE style).

References: the clips, plus `plans` diffused plans of their training captions from the standing
pose (controller.plan_references; the planner is the default one, or $INSACTOR_PLANNER_MODEL), plus
`errands` walks from the planner's corpus that start and stop standing.
Each round: (1) collect MuJoCo rollouts with the current policy (reference PD tracking in round 0)
with demo replay; (2) fit the world model to all recorded ticks with a multi-step loss; (3) train
the CVAE by backpropagating the paper's objective, trajectory reconstruction against the reference
plus lambda * KL(q(z | s, s') || N(0, I)), through rollouts of the frozen world model. With
`rate_limit` the decoder's targets pass through the robot config's soft rate limit
(controller.target_rate_limit) in collection and in the world-model rollouts alike, each rollout
starting from the targets its buffer row was preceded by. Checkpoints after every round make
training resumable.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from insactor.controller.plan_references import training_caption_clips, training_errands, training_plans
from insactor.controller.reference import ReferenceMotion, TargetParts, reference_from_clip
from insactor.controller.skill_features import qstate
from insactor.controller.training.collect import Collector, Transitions
from insactor.controller.training.config import SkillTrainConfig
from insactor.controller.training.nets import MixedPrecision, SkillCVAE, SkillNetConfig, WorldModel, cpu_has_bf16_matmul
from insactor.controller.training.torch_kinematics import HumanoidFK, heading_frame_bodies, quat_to_mat, target_features, yaw_mat
from insactor.datasets.deepmimic import import_clip
from insactor.robot import RobotConfig, load_robot
from insactor.sim.layout import FREE_JOINT_QVEL
from insactor.sim.model import build_model, model_index
from insactor.sim.rotations import heading_angle

class RefTensors:
    """All reference motions flattened into torch tensors indexed by (offset of motion + frame)."""

    def __init__(self, refs: list[ReferenceMotion], layout):
        self.offsets = np.concatenate([[0], np.cumsum([r.frames for r in refs])[:-1]])
        parts = [TargetParts.of(r, layout) for r in refs]

        def cat(name):
            return torch.tensor(np.concatenate([getattr(p, name) for p in parts]), dtype=torch.float32)

        self.xy, self.yaw = cat("xy"), cat("yaw")
        self.body_pos = cat("body_pos")
        quat = cat("body_quat")
        self.body_rot = quat_to_mat(quat)
        self.root_linvel, self.root_angvel, self.hinges = cat("root_linvel"), cat("root_angvel"), cat("hinges")
        self.hinge_vel = torch.tensor(np.concatenate([r.qvel[:, FREE_JOINT_QVEL:] for r in refs]), dtype=torch.float32)
        self.world_pos = torch.tensor(np.concatenate([r.world_body_pos for r in refs]), dtype=torch.float32)
        self.world_rot = yaw_mat(self.yaw)[:, None] @ self.body_rot

    def target(self, g: torch.Tensor, xy: torch.Tensor, yaw: torch.Tensor) -> torch.Tensor:
        return target_features(xy, yaw, self.xy[g], self.yaw[g], self.body_pos[g], self.body_rot[g],
                               self.root_linvel[g], self.root_angvel[g], self.hinges[g])


def _sim_tensors(qpos: np.ndarray, qvel: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    return (torch.tensor(qstate(qpos, qvel), dtype=torch.float32), torch.tensor(qpos[:, :2], dtype=torch.float32),
            torch.tensor(heading_angle(qpos[:, 3:7]), dtype=torch.float32))


class SkillTrainer:
    """Holds the models, the replay buffer and the optimisers of one training run."""

    def __init__(self, config: SkillTrainConfig, out_dir: Path, robot: RobotConfig | None = None, log=print):
        torch.set_num_threads(config.threads)
        MixedPrecision.enabled = config.bf16 and cpu_has_bf16_matmul()
        if config.bf16 and not MixedPrecision.enabled:
            log("this CPU has no bfloat16 matmul (no avx512_bf16 or amx_bf16 flag): training in float32")
        torch.manual_seed(config.seed)
        self.config = config
        self.out_dir = out_dir
        self.log = log
        self.robot = robot or load_robot()
        self.model = build_model(self.robot)
        self.index = model_index(self.model, self.robot)
        self.refs = [reference_from_clip(import_clip(c, self.robot), self.robot, model=self.model) for c in config.clips]
        self.families = list(config.clips) + training_caption_clips(list(config.clips), config.plans)
        self.families += ["errands"] * config.errands
        """The family each reference is scored under in the curve: its clip (a plan: its caption's clip)."""
        if config.plans:
            self.refs += training_plans(self.robot, self.model, list(config.clips), config.plans, config.seed,
                                        root_from_feet=config.plan_root == "feet")
        if config.errands:
            self.refs += training_errands(self.robot, self.model, config.errands, config.seed)
        self.fk = HumanoidFK(self.model, self.index)
        step = np.array(self.robot.max_target_step_rad) if config.rate_limit else None
        self.max_step_rad = None if step is None else torch.tensor(step, dtype=torch.float32)
        self.collector = Collector(self.robot, self.refs, config.worlds, config.seed, config.noise_rad, config.reset_error_m,
                                   max_step_rad=step)
        self.ref = RefTensors(self.refs, self.collector.worlds[0].layout)
        self.wm = WorldModel(self.fk)
        lo, hi = (torch.tensor(v, dtype=torch.float32) for v in (self.collector.lo, self.collector.hi))
        self.skill = SkillCVAE(SkillNetConfig(latent_dim=config.latent_dim, variant=config.variant), lo, hi, self.fk.sizes)
        self.wm_opt = torch.optim.AdamW(self.wm.net.parameters(), lr=config.lr)
        self.skill_opt = torch.optim.AdamW(self.skill.parameters(), lr=config.lr)
        self.buffer: Transitions | None = None
        self.round = 0
        self.history: list[dict] = []
        self.started_s = time.time()
        self.elapsed_before_s = 0.0

    # --- data -------------------------------------------------------------------------------
    def collect(self) -> dict:
        policy = None if self.round == 0 else self.numpy_policy()
        resets_before = self.collector.next_episode
        ticks_before = self.collector.ticks_per_ref.copy()
        failures_before = self.collector.failures_per_ref.copy()
        fresh = self.collector.run(self.config.ticks_per_round, policy)
        items = [fresh] if self.buffer is None else [self.buffer, fresh]
        buf = Transitions.concat(items)
        if len(buf) > self.config.replay_size:
            buf = Transitions(*[getattr(buf, f)[-self.config.replay_size:] for f in Transitions.__dataclass_fields__])
        self.buffer = buf
        ticks = len(fresh)
        return {"ticks": ticks, "episodes_per_1k_ticks": 1000.0 * (self.collector.next_episode - resets_before) / ticks,
                "failures_per_1k_ticks_by_family": self._failures_by_family(self.collector.ticks_per_ref - ticks_before,
                                                                             self.collector.failures_per_ref - failures_before)}

    def _failures_by_family(self, ticks: np.ndarray, failures: np.ndarray) -> dict[str, float]:
        """Falls and strayed bodies per 1,000 collected ticks, for each family that was collected on."""
        out = {}
        for family in dict.fromkeys(self.families):
            mine = np.array([f == family for f in self.families])
            n = int(ticks[mine].sum())
            if n:
                out[family] = round(1000.0 * float(failures[mine].sum()) / n, 2)
        return out

    def numpy_policy(self):
        skill = self.skill

        def act(cur: np.ndarray, tgt: np.ndarray) -> np.ndarray:
            with torch.no_grad():
                targets, _ = skill(torch.tensor(cur, dtype=torch.float32), torch.tensor(tgt, dtype=torch.float32), sample=True)
            return targets.numpy()

        return act

    def limit(self, raw: torch.Tensor, last: torch.Tensor) -> torch.Tensor:
        """controller.target_rate_limit.soft_rate_limit in torch (the identity without a rate limit)."""
        if self.max_step_rad is None:
            return raw
        return last + self.max_step_rad * torch.tanh((raw - last) / self.max_step_rad)

    # --- world model ------------------------------------------------------------------------
    def _wm_targets(self, buf: Transitions) -> torch.Tensor:
        q0, xy0, yaw0 = _sim_tensors(buf.qpos, buf.qvel)
        q1, xy1, yaw1 = _sim_tensors(buf.next_qpos, buf.next_qvel)
        d = xy1 - xy0
        c, s = torch.cos(-yaw0), torch.sin(-yaw0)
        local = torch.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]], -1)
        dyaw = torch.remainder(yaw1 - yaw0 + np.pi, 2 * np.pi) - np.pi
        return torch.cat([q1 - q0, local, dyaw[:, None]], -1)

    def train_world_model(self) -> float:
        buf = self.buffer
        c = self.config
        q, xy, yaw = _sim_tensors(buf.qpos, buf.qvel)
        targets = torch.tensor(buf.targets, dtype=torch.float32)
        deltas = self._wm_targets(buf)
        with torch.no_grad():
            self.wm.inp.fit(self.wm.inputs(q, targets))
            self.wm.out.fit(deltas)
        h = c.wm_horizon
        episode = buf.episode
        valid = np.nonzero(episode[: len(episode) - h] == episode[h:])[0]
        scale = self.wm.out.std
        losses = []
        for _ in range(c.wm_steps):
            start = torch.tensor(np.random.choice(valid, c.wm_batch))
            qs, pxy, pyaw = q[start], xy[start], yaw[start]
            loss = 0.0
            for k in range(h):
                i = start + k
                qs, pxy, pyaw = self.wm.step(qs, pxy, pyaw, targets[i])
                true_q, true_xy, true_yaw = q[i + 1], xy[i + 1], yaw[i + 1]
                err_q = (qs - true_q) / scale[: qs.shape[-1]]
                err_xy = (pxy - true_xy) / scale[-3:-1]
                err_yaw = (torch.remainder(pyaw - true_yaw + np.pi, 2 * np.pi) - np.pi) / scale[-1]
                loss = loss + err_q.abs().mean() + 0.1 * (err_xy.abs().mean() + err_yaw.abs().mean())
            loss = loss / h
            self.wm_opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.wm.net.parameters(), 1.0)
            self.wm_opt.step()
            losses.append(float(loss.detach()))
        return float(np.mean(losses[-50:]))

    # --- skills -----------------------------------------------------------------------------
    def _trainable_starts(self, horizon: int) -> np.ndarray:
        """Buffer rows whose reference has `horizon` more frames; refits the CVAE's normalisers on them."""
        buf = self.buffer
        lengths = np.array([r.frames for r in self.refs])
        ok = np.nonzero(buf.frame + horizon < lengths[buf.ref_id])[0]
        cur_sample, tgt_sample = self._feature_sample(buf, ok)
        with torch.no_grad():
            self.skill.cur_norm.fit(cur_sample)
            self.skill.tgt_norm.fit(tgt_sample)
        return ok

    def warm_start_skills(self) -> float:
        """Fit the CVAE to give the reference's next hinge angles as PD targets (open-loop PD tracking),
        so that policy training starts from actions the world model has seen instead of a limp body."""
        buf = self.buffer
        c = self.config
        ok = self._trainable_starts(1)
        losses = []
        for _ in range(c.warm_start_steps):
            pick = np.random.choice(ok, c.policy_batch)
            qs, xy, yaw = _sim_tensors(buf.qpos[pick], buf.qvel[pick])
            body_pos, _ = heading_frame_bodies(self.fk, qs)
            g = torch.tensor(self.ref.offsets[buf.ref_id[pick]] + buf.frame[pick] + 1)
            raw, kl = self.skill(torch.cat([qs, body_pos.flatten(-2)], -1), self.ref.target(g, xy, yaw), sample=True)
            act = self.limit(raw, torch.tensor(buf.last_targets[pick], dtype=torch.float32))
            loss = ((act - self.ref.hinges[g]).abs().mean(-1) + c.kl_weight * kl).mean()
            self.skill_opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.skill.parameters(), 1.0)
            self.skill_opt.step()
            losses.append(float(loss.detach()))
        return float(np.mean(losses[-50:]))

    def train_skills(self) -> dict:
        buf = self.buffer
        c = self.config
        h = c.policy_horizon
        ok = self._trainable_starts(h)
        w = c.loss_weights
        for p in self.wm.parameters():
            p.requires_grad_(False)
        logs = {"pos_m": [], "kl": [], "loss": []}
        for _ in range(c.policy_steps):
            pick = np.random.choice(ok, c.policy_batch)
            qs, xy, yaw = _sim_tensors(buf.qpos[pick], buf.qvel[pick])
            g0 = torch.tensor(self.ref.offsets[buf.ref_id[pick]] + buf.frame[pick])
            act = torch.tensor(buf.last_targets[pick], dtype=torch.float32)
            loss, pos_err, kl_sum = 0.0, 0.0, 0.0
            body_pos, _ = heading_frame_bodies(self.fk, qs)
            for k in range(h):
                g = g0 + k + 1
                cur = torch.cat([qs, body_pos.flatten(-2)], -1)
                tgt = self.ref.target(g, xy, yaw)
                raw, kl = self.skill(cur, tgt, sample=True)
                act = self.limit(raw, act)
                qs, xy, yaw = self.wm.step(qs, xy, yaw, act)
                body_pos, rot_h = heading_frame_bodies(self.fk, qs)
                turn = yaw_mat(yaw)
                world_pos = (turn[:, None] @ body_pos.unsqueeze(-1)).squeeze(-1)
                world_pos = world_pos + torch.cat([xy, torch.zeros_like(xy[:, :1])], -1)[:, None]
                world_rot = turn[:, None] @ rot_h
                e_pos = (world_pos - self.ref.world_pos[g]).norm(dim=-1).mean(-1)
                e_rot = (world_rot - self.ref.world_rot[g]).abs().mean((-1, -2, -3))
                e_hinge = (qs[:, self.fk.sizes.qstate_hinges] - self.ref.hinges[g]).abs().mean(-1)
                e_vel = (qs[:, self.fk.sizes.qstate_hinge_rates] - self.ref.hinge_vel[g]).abs().mean(-1)
                step_loss = w["pos"] * e_pos + w["rot"] * e_rot + w["hinge"] * e_hinge + w["vel"] * e_vel
                loss = loss + (step_loss + c.kl_weight * kl).mean()
                pos_err = pos_err + e_pos.mean()
                kl_sum = kl_sum + kl.mean()
            loss = loss / h
            self.skill_opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.skill.parameters(), 1.0)
            self.skill_opt.step()
            logs["pos_m"].append(float(pos_err.detach()) / h)
            logs["kl"].append(float(kl_sum.detach()) / h)
            logs["loss"].append(float(loss.detach()))
        for p in self.wm.parameters():
            p.requires_grad_(True)
        return {k: float(np.mean(v[-50:])) for k, v in logs.items()}

    def _feature_sample(self, buf: Transitions, ok: np.ndarray, n: int = 20000):
        pick = np.random.choice(ok, min(n, len(ok)), replace=False)
        qs, xy, yaw = _sim_tensors(buf.qpos[pick], buf.qvel[pick])
        body_pos, _ = heading_frame_bodies(self.fk, qs)
        g = torch.tensor(self.ref.offsets[buf.ref_id[pick]] + buf.frame[pick] + 1)
        with torch.no_grad():
            return torch.cat([qs, body_pos.flatten(-2)], -1), self.ref.target(g, xy, yaw)

    # --- loop, checkpoints ------------------------------------------------------------------
    def elapsed_s(self) -> float:
        return self.elapsed_before_s + time.time() - self.started_s

    def run_round(self) -> dict:
        t0 = time.time()
        stats = {"round": self.round}
        stats.update({f"collect_{k}": v for k, v in self.collect().items()})
        t1 = time.time()
        stats["wm_loss"] = self.train_world_model()
        t2 = time.time()
        if self.round == 0 and self.config.warm_start_steps:
            stats["warm_start_loss"] = self.warm_start_skills()
        stats.update({f"skill_{k}": v for k, v in self.train_skills().items()})
        t3 = time.time()
        stats.update({"collect_s": t1 - t0, "wm_s": t2 - t1, "skill_s": t3 - t2, "elapsed_s": self.elapsed_s(),
                      "buffer": len(self.buffer)})
        self.round += 1
        self.history.append(stats)
        return stats

    def save(self) -> Path:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        path = self.out_dir / "checkpoint.pt"
        torch.save({
            "config": asdict(self.config), "round": self.round, "history": self.history, "elapsed_s": self.elapsed_s(),
            "wm": self.wm.state_dict(), "skill": self.skill.state_dict(),
            "wm_opt": self.wm_opt.state_dict(), "skill_opt": self.skill_opt.state_dict(),
        }, path.with_suffix(".tmp"))
        path.with_suffix(".tmp").replace(path)
        replay = self.out_dir / "replay.npz"
        with open(replay.with_suffix(".tmp"), "wb") as out:
            np.savez(out, **{name: getattr(self.buffer, name) for name in Transitions.__dataclass_fields__})
        replay.with_suffix(".tmp").replace(replay)
        return path

    def load(self) -> None:
        ckpt = torch.load(self.out_dir / "checkpoint.pt", weights_only=False)
        self.wm.load_state_dict(ckpt["wm"])
        self.skill.load_state_dict(ckpt["skill"])
        self.wm_opt.load_state_dict(ckpt["wm_opt"])
        self.skill_opt.load_state_dict(ckpt["skill_opt"])
        self.round, self.history, self.elapsed_before_s = ckpt["round"], ckpt["history"], ckpt["elapsed_s"]
        replay_path = self.out_dir / "replay.npz"
        replay = np.load(replay_path) if replay_path.exists() else None
        missing = [] if replay is None else [f for f in Transitions.__dataclass_fields__ if f not in replay.files]
        if replay is not None and not missing:
            self.buffer = Transitions(**{f: replay[f] for f in Transitions.__dataclass_fields__})
        elif replay is None:
            self.log("no replay.npz beside the checkpoint: the buffer starts empty and refills from this round")
        else:
            self.log(f"{replay_path} lacks {', '.join(missing)} (an older format): the buffer starts empty and refills from this round")


def train(config: SkillTrainConfig, out_dir: Path, resume: bool = False, log=print,
          robot: RobotConfig | None = None) -> SkillTrainer:
    """Run (or resume) training for `config.rounds` rounds, checkpointing after each."""
    trainer = SkillTrainer(config, out_dir, robot=robot, log=log)
    if resume and (out_dir / "checkpoint.pt").exists():
        trainer.load()
        log(f"resumed at round {trainer.round} ({trainer.elapsed_before_s / 60:.1f} min trained)")
    while trainer.round < config.rounds:
        stats = trainer.run_round()
        trainer.save()
        log(json.dumps(stats))
        sys.stdout.flush()
    return trainer
