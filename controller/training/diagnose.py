"""Where the world model and MuJoCo disagree about a checkpoint's policy (a training diagnostic).

`python -m insactor.controller.training.diagnose RUN_DIR [--robot FILE] [--starts N] [--ticks T]`
runs the checkpoint's policy closed loop, from the same reference frames, once in the learned
world model and once in MuJoCo, and prints one JSON line: the mean body position error against
the reference every 5 ticks in both, and the fraction of its PD targets (on replay states) that
fall outside the joint ranges. A policy that tracks in the model but not in MuJoCo is exploiting
the model's errors.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from insactor.controller.reference import TargetParts
from insactor.controller.skill_features import PlanTargets, heading, world_features
from insactor.controller.training.config import SkillTrainConfig
from insactor.controller.training.torch_kinematics import heading_frame_bodies, yaw_mat
from insactor.controller.training.train_skills import SkillTrainer, _sim_tensors
from insactor.robot import load_robot
from insactor.sim.world import World


def load_trainer(run: Path, robot_path: Path | None) -> SkillTrainer:
    """The run's trainer with its checkpoint's networks and replay buffer."""
    ckpt = torch.load(run / "checkpoint.pt", weights_only=False)
    config = SkillTrainConfig(**{k: (tuple(v) if k == "clips" else v) for k, v in ckpt["config"].items()})
    config = replace(config, collect_workers=1)
    trainer = SkillTrainer(config, run, robot=load_robot(robot_path), log=lambda m: None)
    trainer.load()
    return trainer


def closed_loop_errors(trainer: SkillTrainer, start: int, ticks: int) -> tuple[list[float], list[float]]:
    """Mean world body-position error per tick in the world model and in MuJoCo, on the first reference."""
    world, ref = World(trainer.robot), trainer.refs[0]
    targets = PlanTargets(TargetParts.of(ref, world.layout))
    world.reset_to_qpos(ref.qpos[start], ref.qvel[start])
    qs, xy, yaw = _sim_tensors(ref.qpos[start][None], ref.qvel[start][None])
    model_err, sim_err = [], []
    with torch.no_grad():
        for k in range(ticks):
            g = torch.tensor([int(trainer.ref.offsets[0] + start + k + 1)])
            body, _ = heading_frame_bodies(trainer.fk, qs)
            act, _ = trainer.skill(torch.cat([qs, body.flatten(-2)], -1), trainer.ref.target(g, xy, yaw), sample=False)
            qs, xy, yaw = trainer.wm.step(qs, xy, yaw, act)
            body, _ = heading_frame_bodies(trainer.fk, qs)
            pos = (yaw_mat(yaw)[:, None] @ body.unsqueeze(-1)).squeeze(-1) + torch.cat([xy, torch.zeros(1, 1)], -1)[:, None]
            model_err.append(float((pos - trainer.ref.world_pos[g]).norm(dim=-1).mean()))
            q = world.data.qpos
            cur = world_features(world)
            tgt = targets.features(start + k + 1, q[:2], heading(q))
            act, _ = trainer.skill(torch.tensor(cur[None], dtype=torch.float32), torch.tensor(tgt[None], dtype=torch.float32), sample=False)
            world.step(act[0].numpy())
            sim_err.append(float(np.linalg.norm(world.data.xpos[world.index.body_ids] - ref.world_body_pos[start + k + 1], axis=-1).mean()))
    return model_err, sim_err


def fraction_outside_range(trainer: SkillTrainer, samples: int = 4000) -> float:
    """Share of the policy's PD targets, on replay states, outside the joint ranges."""
    buf = trainer.buffer
    pick = np.random.default_rng(0).choice(len(buf), min(samples, len(buf)), replace=False)
    qs, xy, yaw = _sim_tensors(buf.qpos[pick], buf.qvel[pick])
    body, _ = heading_frame_bodies(trainer.fk, qs)
    g = torch.tensor(trainer.ref.offsets[buf.ref_id[pick]] + buf.frame[pick] + 1)
    with torch.no_grad():
        act, _ = trainer.skill(torch.cat([qs, body.flatten(-2)], -1), trainer.ref.target(g, xy, yaw), sample=False)
    act = act.numpy()
    return float(((act < trainer.collector.lo) | (act > trainer.collector.hi)).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="training run folder (checkpoint.pt + replay.npz)")
    parser.add_argument("--robot", type=Path)
    parser.add_argument("--starts", type=int, default=4)
    parser.add_argument("--ticks", type=int, default=30)
    args = parser.parse_args()
    trainer = load_trainer(args.run, args.robot)
    rng = np.random.default_rng(1)
    starts = [int(s) for s in rng.integers(0, trainer.refs[0].frames - args.ticks - 1, args.starts)]
    rows = []
    for start in starts:
        model_err, sim_err = closed_loop_errors(trainer, start, args.ticks)
        rows.append({"start": start, "model_error_m": [round(e, 3) for e in model_err[4::5]],
                     "mujoco_error_m": [round(e, 3) for e in sim_err[4::5]]})
    print(json.dumps({"run": str(args.run), "round": trainer.round, "reference": trainer.refs[0].name,
                      "every_ticks": 5, "rollouts": rows, "targets_outside_range": fraction_outside_range(trainer)}))


if __name__ == "__main__":
    main()
