"""Run by test_distributed_training under torchrun with two processes: one round's world-model,
warm-start and skill updates of the two processes, each on its slice of every minibatch, against
one process's updates on the whole minibatches from the same buffer and weights. Prints the
largest weight difference and the largest weight change. The latent samples are zeroed: they are
drawn per process, so only then do both see the same numbers."""

import copy
import sys
from pathlib import Path

import torch

from insactor.controller.training.config import SkillTrainConfig
from insactor.controller.training.train_skills import SkillTrainer
from insactor.distributed import setup_distributed

torch.set_num_threads(1)
torch.randn_like = torch.zeros_like
dist = setup_distributed(cpu=True)
config = SkillTrainConfig(clips=("humanoid3d_walk",), worlds=2, ticks_per_round=30, wm_steps=2, wm_batch=31,
                          policy_steps=2, policy_batch=15, policy_horizon=4, warm_start_steps=2)
run = Path(sys.argv[1])
both = SkillTrainer(config, run, log=lambda m: None, dist=dist)
both.collect()
start = copy.deepcopy((both.wm.state_dict(), both.skill.state_dict()))


def train_round(trainer: SkillTrainer) -> None:
    trainer.train_world_model()
    trainer.warm_start_skills()
    trainer.train_skills()


train_round(both)
if dist.rank == 0:
    alone = SkillTrainer(config, run, log=lambda m: None)
    alone.buffer = both.buffer
    alone.wm.load_state_dict(start[0])
    alone.skill.load_state_dict(start[1])
    train_round(alone)
    ours = {**both.wm.state_dict(), **both.skill.state_dict()}
    theirs = {**alone.wm.state_dict(), **alone.skill.state_dict()}
    before = {**start[0], **start[1]}
    difference = max(float((ours[k] - theirs[k]).abs().max()) for k in ours)
    change = max(float((ours[k] - before[k]).abs().max()) for k in ours)
    print(f"difference {difference} change {change}")
both.close()
torch.distributed.barrier()
torch.distributed.destroy_process_group()
