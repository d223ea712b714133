"""torchrun helpers shared by the training commands (torch): this process's place in the job,
agreeing to stop, and passing Python objects between the processes.

Without torchrun (WORLD_SIZE unset or 1) every helper is the one-process identity, so the same
training code runs alone or under `torchrun --nproc_per_node N`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import torch
import torch.distributed as tdist


@dataclass(frozen=True)
class Dist:
    """This process's place in a torchrun job (world_size 1 without torchrun)."""

    rank: int
    world_size: int
    device: torch.device

    @property
    def writes(self) -> bool:
        """Whether this process writes the run's files and log (rank 0)."""
        return self.rank == 0


def setup_distributed(cpu: bool = False) -> Dist:
    """Join the torchrun process group when launched by torchrun: gloo on CPU, nccl on GPU.
    `cpu`: gloo and the CPU even where a GPU is (for training that runs on the CPU only)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    cuda = torch.cuda.is_available() and not cpu
    if world > 1 and not tdist.is_initialized():
        tdist.init_process_group(backend="nccl" if cuda else "gloo")
    rank = tdist.get_rank() if world > 1 else 0
    local = int(os.environ.get("LOCAL_RANK", "0"))
    if cuda:
        torch.cuda.set_device(local)
    return Dist(rank, world, torch.device(f"cuda:{local}") if cuda else torch.device("cpu"))


def local_world_size() -> int:
    """How many processes of this torchrun job run on this machine (1 without torchrun)."""
    return int(os.environ.get("LOCAL_WORLD_SIZE", "1"))


def stop_all(dist: Dist, mine: bool) -> bool:
    """True when any process wants to stop (all processes agree, so DDP never hangs)."""
    if dist.world_size == 1:
        return mine
    flag = torch.tensor([1.0 if mine else 0.0], device=dist.device)
    tdist.all_reduce(flag, op=tdist.ReduceOp.MAX)
    return bool(flag.item() > 0)


def gather_objects(dist: Dist, obj: Any) -> list[Any]:
    """Every process's `obj`, in rank order, on every process (`[obj]` alone)."""
    if dist.world_size == 1:
        return [obj]
    out: list[Any] = [None] * dist.world_size
    tdist.all_gather_object(out, obj)
    return out


def broadcast_object(dist: Dist, obj: Any) -> Any:
    """Rank 0's `obj` on every process (the others pass anything, e.g. None)."""
    if dist.world_size == 1:
        return obj
    box = [obj]
    tdist.broadcast_object_list(box, src=0)
    return box[0]


def sum_over_processes(dist: Dist, values: torch.Tensor) -> torch.Tensor:
    """The element-wise sum of `values` over the processes, in float64 (one process: its own values)."""
    total = values.to(torch.float64).clone()
    if dist.world_size > 1:
        tdist.all_reduce(total)
    return total
