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
starting from the targets its buffer row was preceded by. With `observe` "estimated" the
behaviour policy acts on the state estimator's view of each world (controller/training/
observation.py) and the CVAE is trained on what the robot would see: at rollout step k its
current features are the world model's state's plus the estimator's error recorded k ticks on
from the rollout's start (the episode's last error held past its end), and its target features
are seen from the root moved by that tick's root error; the world model still learns the true
dynamics from the true states. Checkpoints after every round make training resumable.

Runs unchanged under `torchrun` (DistributedDataParallel, gloo on the CPU): each process collects
its share of the worlds (in `collect_workers` worker processes of its own) and all processes then
hold the whole round's transitions; each update's minibatch is drawn once for all processes and
each process backpropagates its slice, the gradients averaged so that the update is that of the
whole minibatch. Rank 0 writes the checkpoint and the log. Randomness is drawn from (seed, round,
phase) and, for the latent samples, the rank, and the checkpoint holds the collection's state, so
a resumed run with the same number of processes goes on exactly as an uninterrupted one.
"""

from __future__ import annotations

import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from insactor.distributed import (Dist, broadcast_object, gather_objects, local_world_size, setup_distributed,
                                  sum_over_processes)
from insactor.controller.plan_references import training_caption_clips, training_errands, training_plans
from insactor.controller.reference import ReferenceMotion, TargetParts, reference_from_clip
from insactor.controller.training.collect import Collector, Transitions
from insactor.controller.training.config import SkillTrainConfig
from insactor.controller.training.nets import MixedPrecision, SkillCVAE, SkillNetConfig, WorldModel, cpu_has_bf16_matmul
from insactor.controller.training.torch_kinematics import HumanoidFK, heading_frame_bodies, qstate, quat_to_mat, target_features, yaw_mat
from insactor.datasets.deepmimic import import_clip
from insactor.errors import UserError
from insactor.robot import RobotConfig, load_robot
from insactor.sim.layout import FREE_JOINT_QVEL
from insactor.sim.model import build_model, model_index
from insactor.sim.rotations import heading_angle
from insactor.sim.standing import size_scale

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
    """qstate (computed in float64), root xy and heading of rows of qpos (N, nq) and qvel (N, nv), as float32 tensors."""
    states = qstate(torch.tensor(qpos, dtype=torch.float64), torch.tensor(qvel, dtype=torch.float64))
    return (states.float(), torch.tensor(qpos[:, :2], dtype=torch.float32),
            torch.tensor(heading_angle(qpos[:, 3:7]), dtype=torch.float32))


def default_collect_workers() -> int:
    """The CPUs this process may use, shared among the torchrun processes on this machine."""
    return max(1, len(os.sched_getaffinity(0)) // local_world_size())


def minibatch_share(batch: int, dist: Dist) -> tuple[slice, float]:
    """This process's rows of a minibatch of `batch` rows and the weight of its mean loss: its share
    of the rows times the process count, so that the gradients DDP averages are the whole
    minibatch's mean loss's."""
    ends = np.cumsum([0] + [len(a) for a in np.array_split(np.arange(batch), dist.world_size)])
    a, b = int(ends[dist.rank]), int(ends[dist.rank + 1])
    return slice(a, b), (b - a) * dist.world_size / batch


@dataclass(frozen=True)
class ObservationErrors:
    """Per replay-buffer row, what the behaviour policy observed minus the truth: the current
    features (observed minus those of `qpos`, `qvel`), the root xy (world frame, m) and heading
    (rad); and the last row of each row's run of its episode in the buffer."""

    current: torch.Tensor
    root_xy: torch.Tensor
    root_yaw: torch.Tensor
    episode_end: np.ndarray

    @staticmethod
    def of(buf: Transitions, fk: HumanoidFK, rows_per_pass: int = 65536) -> "ObservationErrors":
        """The errors of a buffer recorded with observe "estimated"."""
        true_cur = []
        with torch.no_grad():
            for a in range(0, len(buf), rows_per_pass):
                qs, _, _ = _sim_tensors(buf.qpos[a:a + rows_per_pass], buf.qvel[a:a + rows_per_pass])
                body_pos, _ = heading_frame_bodies(fk, qs)
                true_cur.append(torch.cat([qs, body_pos.flatten(-2)], -1))
        yaw_error = buf.observed_root[:, 2] - heading_angle(buf.qpos[:, 3:7])
        runs_end = np.append(np.nonzero(buf.episode[1:] != buf.episode[:-1])[0], len(buf) - 1)
        return ObservationErrors(
            current=torch.tensor(buf.observed_features, dtype=torch.float32) - torch.cat(true_cur),
            root_xy=torch.tensor(buf.observed_root[:, :2] - buf.qpos[:, :2], dtype=torch.float32),
            root_yaw=torch.tensor(np.angle(np.exp(1j * yaw_error)), dtype=torch.float32),
            episode_end=runs_end[np.searchsorted(runs_end, np.arange(len(buf)))])

    def ahead(self, rows: np.ndarray, ticks: int) -> np.ndarray:
        """The rows `ticks` on from `rows` in their episodes, held at the episode's last row."""
        return np.minimum(rows + ticks, self.episode_end[rows])

    def observed(self, rows: np.ndarray, cur: torch.Tensor, xy: torch.Tensor,
                 yaw: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Current features and root xy and heading of states as the policy observed them with the errors of `rows`."""
        r = torch.as_tensor(rows)
        return cur + self.current[r], xy + self.root_xy[r], yaw + self.root_yaw[r]


OBSERVED_FIELDS = ("observed_features", "observed_root")
"""The Transitions fields of what the policy observed: a replay buffer without them was collected
observing the true state (zero columns)."""

PHASES = ("collect", "world_model", "warm_start", "skills")
"""The parts of a round, each with its own random numbers (`SkillTrainer.phase_rng`)."""


class _Objective(nn.Module):
    """A loss of `net`'s parameters as one forward call (`forward(loss_fn, *args)` returns
    `loss_fn(*args)`): DistributedDataParallel then sees one forward and one backward an update,
    however often the loss runs the net (a rollout runs it once a tick)."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, loss_fn, *args):
        return loss_fn(*args)


class SkillTrainer:
    """Holds the models, the replay buffer and the optimisers of one training run (of this process
    of a torchrun job: `dist`)."""

    def __init__(self, config: SkillTrainConfig, out_dir: Path, robot: RobotConfig | None = None, log=print,
                 dist: Dist | None = None):
        torch.set_num_threads(config.threads)
        self.dist = dist or Dist(0, 1, torch.device("cpu"))
        MixedPrecision.enabled = config.bf16 and cpu_has_bf16_matmul()
        if config.bf16 and not MixedPrecision.enabled:
            log("this CPU has no bfloat16 matmul (no avx512_bf16 or amx_bf16 flag): training in float32")
        torch.manual_seed(config.seed)
        self.config = config
        self.out_dir = out_dir
        self.log = log
        self.robot = robot or load_robot()
        self.position_scale = 1.0 / size_scale(self.robot)
        """The position loss counts the robot's errors in the character's metres (the loss weights
        were chosen for the character), so that a smaller robot weighs them as much."""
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
        share = np.array_split(np.arange(config.worlds), self.dist.world_size)[self.dist.rank]
        if not len(share):
            raise UserError(f"--worlds {config.worlds} cannot be shared by {self.dist.world_size} processes: "
                            "give each process at least one world")
        self.collector = Collector(self.robot, self.refs, range(int(share[0]), int(share[-1]) + 1), config.seed,
                                   config.noise_rad, config.reset_error_m, max_step_rad=step, workers=config.collect_workers,
                                   stream=self.dist.rank, streams=self.dist.world_size, observe=config.observe,
                                   standing_starts=np.arange(len(self.refs)) >= len(config.clips),
                                   standing_start_share=config.standing_start_share)
        self.ref = RefTensors(self.refs, self.index.layout)
        self.wm = WorldModel(self.fk)
        lo, hi = (torch.tensor(v, dtype=torch.float32) for v in (self.collector.lo, self.collector.hi))
        self.skill = SkillCVAE(SkillNetConfig(latent_dim=config.latent_dim, variant=config.variant), lo, hi, self.fk.sizes)
        self.wm_opt = torch.optim.AdamW(self.wm.net.parameters(), lr=config.lr)
        self.skill_opt = torch.optim.AdamW(self.skill.parameters(), lr=config.lr)
        self.wm_objective = self._distributed(_Objective(self.wm))
        self.skill_objective = self._distributed(_Objective(self.skill))
        self.buffer: Transitions | None = None
        self._errors: tuple[Transitions, ObservationErrors] | None = None
        """The observation errors and the buffer they are of (observe "estimated")."""
        self.round = 0
        self.history: list[dict] = []
        self.started_s = time.time()
        self.elapsed_before_s = 0.0

    # --- processes, randomness --------------------------------------------------------------
    def _distributed(self, objective: _Objective) -> nn.Module:
        """The objective itself alone, DistributedDataParallel over it under torchrun."""
        if self.dist.world_size == 1:
            return objective
        return nn.parallel.DistributedDataParallel(objective, forward_sync_buffers=False)

    def phase_rng(self, phase: str) -> np.random.Generator:
        """The generator of a phase of this round, the same in every process (minibatches are drawn
        for all processes together, each takes its slice) and after a resume."""
        return np.random.default_rng([self.config.seed, self.round, PHASES.index(phase)])

    def _seed_torch(self, phase: str) -> None:
        """Seed torch's generator (the latent samples) for a phase of this round in this process."""
        seq = np.random.default_rng([self.config.seed, self.round, PHASES.index(phase), self.dist.rank])
        torch.manual_seed(int(seq.integers(2**62)))

    def _descend(self, objective: nn.Module, opt: torch.optim.Optimizer, params, weight: float, loss_fn, *args) -> list[float]:
        """One update: the objective's loss (and logged terms) on this process's rows, weighted, one
        gradient step with clipping; returns the loss and terms times this process's share of the rows."""
        loss, *terms = objective(loss_fn, *args)
        opt.zero_grad()
        (loss * weight).backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        share = weight / self.dist.world_size
        return [share * float(t.detach()) for t in (loss, *terms)]

    def _mean_of_last(self, rows: list[list[float]], n: int = 50) -> list[float]:
        """The means over the last `n` updates of the logged terms, summed over the processes' shares."""
        if not rows:
            return [float("nan")]
        per_update = sum_over_processes(self.dist, torch.tensor(rows, dtype=torch.float64)).numpy()
        return [float(np.mean(np.ascontiguousarray(column[-n:]))) for column in per_update.T]

    def close(self) -> None:
        """Stop the collection's worker processes."""
        self.collector.close()

    # --- data -------------------------------------------------------------------------------
    def collect(self) -> dict:
        self._seed_torch("collect")
        policy = None if self.round == 0 else self.numpy_policy()
        resets_before = self.collector.next_episode
        ticks_before = self.collector.ticks_per_ref.copy()
        failures_before = self.collector.failures_per_ref.copy()
        fresh = self.collector.run(self.config.ticks_per_round, policy)
        mine = (fresh, self.collector.next_episode - resets_before, self.collector.ticks_per_ref - ticks_before,
                self.collector.failures_per_ref - failures_before)
        parts = gather_objects(self.dist, mine)
        fresh = Transitions.concat([p[0] for p in parts])
        resets, ticks_per_ref, failures_per_ref = (sum(p[i] for p in parts) for i in (1, 2, 3))
        items = [fresh] if self.buffer is None else [self.buffer, fresh]
        buf = Transitions.concat(items)
        if len(buf) > self.config.replay_size:
            buf = Transitions(*[getattr(buf, f)[-self.config.replay_size:] for f in Transitions.__dataclass_fields__])
        self.buffer = buf
        ticks = len(fresh)
        return {"ticks": ticks, "episodes_per_1k_ticks": 1000.0 * resets / ticks,
                "failures_per_1k_ticks_by_family": self._failures_by_family(ticks_per_ref, failures_per_ref)}

    def _failures_by_family(self, ticks: np.ndarray, failures: np.ndarray) -> dict[str, float]:
        """Falls and strayed bodies per 1,000 collected ticks, for each family that was collected on."""
        out = {}
        for family in dict.fromkeys(self.families):
            mine = np.array([f == family for f in self.families])
            n = int(ticks[mine].sum())
            if n:
                out[family] = round(1000.0 * float(failures[mine].sum()) / n, 2)
        return out

    def observation_errors(self) -> ObservationErrors | None:
        """The buffer's observation errors (None when the policy observes the true state)."""
        if self.config.observe == "true":
            return None
        if self._errors is None or self._errors[0] is not self.buffer:
            self._errors = self.buffer, ObservationErrors.of(self.buffer, self.fk)
        return self._errors[1]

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

        def rollout_loss(start: torch.Tensor) -> tuple[torch.Tensor]:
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
            return (loss / h,)

        rng = self.phase_rng("world_model")
        rows, weight = minibatch_share(c.wm_batch, self.dist)
        losses = []
        for _ in range(c.wm_steps):
            start = torch.tensor(rng.choice(valid, c.wm_batch)[rows])
            losses.append(self._descend(self.wm_objective, self.wm_opt, self.wm.net.parameters(), weight, rollout_loss, start))
        return self._mean_of_last(losses)[0]

    # --- skills -----------------------------------------------------------------------------
    def _trainable_starts(self, horizon: int, rng: np.random.Generator) -> np.ndarray:
        """Buffer rows whose reference has `horizon` more frames; refits the CVAE's normalisers on them."""
        buf = self.buffer
        lengths = np.array([r.frames for r in self.refs])
        ok = np.nonzero(buf.frame + horizon < lengths[buf.ref_id])[0]
        cur_sample, tgt_sample = self._feature_sample(buf, ok, rng)
        with torch.no_grad():
            self.skill.cur_norm.fit(cur_sample)
            self.skill.tgt_norm.fit(tgt_sample)
        return ok

    def warm_start_skills(self) -> float:
        """Fit the CVAE to give the reference's next hinge angles as PD targets (open-loop PD tracking),
        so that policy training starts from actions the world model has seen instead of a limp body."""
        buf = self.buffer
        c = self.config
        rng = self.phase_rng("warm_start")
        self._seed_torch("warm_start")
        ok = self._trainable_starts(1, rng)
        errors = self.observation_errors()

        def imitation_loss(pick: np.ndarray) -> tuple[torch.Tensor]:
            qs, xy, yaw = _sim_tensors(buf.qpos[pick], buf.qvel[pick])
            body_pos, _ = heading_frame_bodies(self.fk, qs)
            g = torch.tensor(self.ref.offsets[buf.ref_id[pick]] + buf.frame[pick] + 1)
            cur = torch.cat([qs, body_pos.flatten(-2)], -1)
            if errors is not None:
                cur, xy, yaw = errors.observed(pick, cur, xy, yaw)
            raw, kl = self.skill(cur, self.ref.target(g, xy, yaw), sample=True)
            act = self.limit(raw, torch.tensor(buf.last_targets[pick], dtype=torch.float32))
            return (((act - self.ref.hinges[g]).abs().mean(-1) + c.kl_weight * kl).mean(),)

        rows, weight = minibatch_share(c.policy_batch, self.dist)
        losses = []
        for _ in range(c.warm_start_steps):
            pick = rng.choice(ok, c.policy_batch)[rows]
            losses.append(self._descend(self.skill_objective, self.skill_opt, self.skill.parameters(), weight, imitation_loss, pick))
        return self._mean_of_last(losses)[0]

    def train_skills(self) -> dict:
        buf = self.buffer
        c = self.config
        h = c.policy_horizon
        rng = self.phase_rng("skills")
        self._seed_torch("skills")
        ok = self._trainable_starts(h, rng)
        errors = self.observation_errors()
        w = c.loss_weights

        def rollout_loss(pick: np.ndarray) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            qs, xy, yaw = _sim_tensors(buf.qpos[pick], buf.qvel[pick])
            g0 = torch.tensor(self.ref.offsets[buf.ref_id[pick]] + buf.frame[pick])
            act = torch.tensor(buf.last_targets[pick], dtype=torch.float32)
            loss, pos_err, kl_sum = 0.0, 0.0, 0.0
            body_pos, _ = heading_frame_bodies(self.fk, qs)
            for k in range(h):
                g = g0 + k + 1
                cur = torch.cat([qs, body_pos.flatten(-2)], -1)
                if errors is None:
                    tgt = self.ref.target(g, xy, yaw)
                else:
                    cur, seen_xy, seen_yaw = errors.observed(errors.ahead(pick, k), cur, xy, yaw)
                    tgt = self.ref.target(g, seen_xy, seen_yaw)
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
                step_loss = w["pos"] * self.position_scale * e_pos + w["rot"] * e_rot + w["hinge"] * e_hinge + w["vel"] * e_vel
                loss = loss + (step_loss + c.kl_weight * kl).mean()
                pos_err = pos_err + e_pos.mean()
                kl_sum = kl_sum + kl.mean()
            return loss / h, pos_err, kl_sum

        for p in self.wm.parameters():
            p.requires_grad_(False)
        rows, weight = minibatch_share(c.policy_batch, self.dist)
        logs = []
        for _ in range(c.policy_steps):
            pick = rng.choice(ok, c.policy_batch)[rows]
            loss, pos_err, kl_sum = self._descend(self.skill_objective, self.skill_opt, self.skill.parameters(), weight,
                                                  rollout_loss, pick)
            logs.append([pos_err / h, kl_sum / h, loss])
        for p in self.wm.parameters():
            p.requires_grad_(True)
        return dict(zip(("pos_m", "kl", "loss"), self._mean_of_last(logs) if logs else [float("nan")] * 3))

    def _feature_sample(self, buf: Transitions, ok: np.ndarray, rng: np.random.Generator, n: int = 20000):
        pick = rng.choice(ok, min(n, len(ok)), replace=False)
        qs, xy, yaw = _sim_tensors(buf.qpos[pick], buf.qvel[pick])
        body_pos, _ = heading_frame_bodies(self.fk, qs)
        g = torch.tensor(self.ref.offsets[buf.ref_id[pick]] + buf.frame[pick] + 1)
        errors = self.observation_errors()
        with torch.no_grad():
            cur = torch.cat([qs, body_pos.flatten(-2)], -1)
            if errors is not None:
                cur, xy, yaw = errors.observed(pick, cur, xy, yaw)
            return cur, self.ref.target(g, xy, yaw)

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
                      "buffer": len(self.buffer), "processes": self.dist.world_size,
                      "collect_workers": self.collector.workers})
        self.round += 1
        self.history.append(stats)
        return stats

    def save(self) -> Path | None:
        """Write checkpoint.pt (with every process's collection state) and replay.npz (rank 0 only;
        every process must call it). Returns the checkpoint's path on rank 0."""
        collectors = gather_objects(self.dist, self.collector.state())
        if not self.dist.writes:
            return None
        self.out_dir.mkdir(parents=True, exist_ok=True)
        path = self.out_dir / "checkpoint.pt"
        torch.save({
            "config": asdict(self.config), "round": self.round, "history": self.history, "elapsed_s": self.elapsed_s(),
            "wm": self.wm.state_dict(), "skill": self.skill.state_dict(),
            "wm_opt": self.wm_opt.state_dict(), "skill_opt": self.skill_opt.state_dict(),
            "collectors": collectors,
        }, path.with_suffix(".tmp"))
        path.with_suffix(".tmp").replace(path)
        replay = self.out_dir / "replay.npz"
        with open(replay.with_suffix(".tmp"), "wb") as out:
            np.savez(out, **{name: getattr(self.buffer, name) for name in Transitions.__dataclass_fields__})
        replay.with_suffix(".tmp").replace(replay)
        return path

    def load(self) -> None:
        """Continue from the run folder's checkpoint and replay buffer (read by rank 0, sent to all)."""
        found = None
        if self.dist.writes:
            ckpt = torch.load(self.out_dir / "checkpoint.pt", weights_only=False)
            replay_path = self.out_dir / "replay.npz"
            replay = dict(np.load(replay_path)) if replay_path.exists() else None
            found = ckpt, replay
        ckpt, replay = broadcast_object(self.dist, found)
        self.wm.load_state_dict(ckpt["wm"])
        self.skill.load_state_dict(ckpt["skill"])
        self.wm_opt.load_state_dict(ckpt["wm_opt"])
        self.skill_opt.load_state_dict(ckpt["skill_opt"])
        self.round, self.history, self.elapsed_before_s = ckpt["round"], ckpt["history"], ckpt["elapsed_s"]
        fields = Transitions.__dataclass_fields__
        missing = [] if replay is None else [f for f in fields if f not in replay and f not in OBSERVED_FIELDS]
        if replay is not None and not missing:
            rows = len(replay["qpos"])
            buffer = Transitions(**{f: replay[f] if f in replay else np.zeros((rows, 0)) for f in fields})
            observed = "estimated" if buffer.observed_features.shape[1] else "true"
            if observed == self.config.observe:
                self.buffer = buffer
            else:
                self.log(f"{self.out_dir / 'replay.npz'} was collected observing the {observed} state, this run observes "
                         f"the {self.config.observe} one: the buffer starts empty and refills from this round")
        elif replay is None:
            self.log("no replay.npz beside the checkpoint: the buffer starts empty and refills from this round")
        else:
            self.log(f"{self.out_dir / 'replay.npz'} lacks {', '.join(missing)} (an older format): the buffer starts empty and refills from this round")
        collectors = ckpt.get("collectors") or []
        resumed = len(collectors) == self.dist.world_size and self.collector.load_state(collectors[self.dist.rank])
        if not resumed:
            saved = "of other worlds, another process count or another observation" if collectors else "none"
            self.log(f"the checkpoint's collection state: {saved}; the worlds start afresh at random reference frames")


def train(config: SkillTrainConfig, out_dir: Path, resume: bool = False, log=print,
          robot: RobotConfig | None = None) -> SkillTrainer:
    """Run (or resume) training for `config.rounds` rounds, checkpointing after each; under torchrun
    every process runs it (rank 0 logs and writes)."""
    dist = setup_distributed(cpu=True)
    trainer = SkillTrainer(config, out_dir, robot=robot, log=log if dist.writes else (lambda m: None), dist=dist)
    try:
        if resume and broadcast_object(dist, (out_dir / "checkpoint.pt").exists() if dist.writes else None):
            trainer.load()
            trainer.log(f"resumed at round {trainer.round} ({trainer.elapsed_before_s / 60:.1f} min trained)")
        while trainer.round < config.rounds:
            stats = trainer.run_round()
            trainer.save()
            trainer.log(json.dumps(stats))
            sys.stdout.flush()
    finally:
        trainer.close()
    if dist.world_size > 1:
        torch.distributed.barrier()
        torch.distributed.destroy_process_group()
    return trainer
