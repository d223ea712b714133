"""Skill training across processes: minibatch shares, an exact resume, two gloo processes updating
as one process on the whole minibatch, and torchrun with two processes training a round and
resuming it."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from insactor.controller.training.config import SkillTrainConfig  # noqa: E402
from insactor.controller.training.train_skills import default_collect_workers, minibatch_share, train  # noqa: E402
from insactor.distributed import Dist  # noqa: E402

TINY = dict(clips=("humanoid3d_walk",), worlds=2, ticks_per_round=20, wm_steps=2, wm_batch=16, policy_steps=2,
            policy_batch=8, policy_horizon=4, warm_start_steps=2)
TIMINGS = ("collect_s", "wm_s", "skill_s", "elapsed_s")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_minibatch_shares_cover_the_batch_and_weigh_to_its_mean():
    for processes in (1, 2, 3):
        shares = [minibatch_share(10, Dist(r, processes, torch.device("cpu"))) for r in range(processes)]
        rows = np.concatenate([np.arange(10)[s] for s, _ in shares])
        np.testing.assert_array_equal(rows, np.arange(10))
        rows_per_process = [s.stop - s.start for s, _ in shares]
        assert sum(w / processes for _, w in shares) == pytest.approx(1.0)
        assert [w for _, w in shares] == pytest.approx([n * processes / 10 for n in rows_per_process])
    assert minibatch_share(10, Dist(0, 1, torch.device("cpu"))) == (slice(0, 10), 1.0)


def test_collect_workers_default_to_the_cpus_shared_by_the_processes_on_the_machine(monkeypatch):
    cpus = len(os.sched_getaffinity(0))
    monkeypatch.delenv("LOCAL_WORLD_SIZE", raising=False)
    assert default_collect_workers() == cpus
    monkeypatch.setenv("LOCAL_WORLD_SIZE", str(cpus + 1))
    assert default_collect_workers() == 1


def test_a_resumed_run_goes_on_exactly_as_an_uninterrupted_one(tmp_path):
    quiet = lambda m: None  # noqa: E731
    straight = train(SkillTrainConfig(**TINY, rounds=2), tmp_path / "straight", log=quiet)
    train(SkillTrainConfig(**TINY, rounds=1), tmp_path / "stopped", log=quiet)
    resumed = train(SkillTrainConfig(**TINY, rounds=2), tmp_path / "stopped", resume=True, log=quiet)
    for name in ("wm", "skill"):
        a, b = getattr(straight, name).state_dict(), getattr(resumed, name).state_dict()
        assert all(torch.equal(a[k], b[k]) for k in a), name
    for field in straight.buffer.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(straight.buffer, field), getattr(resumed.buffer, field))
    untimed = lambda h: [{k: v for k, v in r.items() if k not in TIMINGS} for r in h]  # noqa: E731
    assert untimed(straight.history) == untimed(resumed.history)


def torchrun_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_addr", "127.0.0.1",
            "--master_port", str(free_port()), *args]


def run_quietly(cmd: list[str]) -> str:
    done = subprocess.run(cmd, env=dict(os.environ, OMP_NUM_THREADS="1"), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_two_processes_update_as_one_process_on_the_whole_minibatch(tmp_path):
    script = Path(__file__).with_name("two_process_updates.py")
    words = run_quietly(torchrun_command(str(script), str(tmp_path))).split()
    difference, change = float(words[words.index("difference") + 1]), float(words[words.index("change") + 1])
    assert change > 0.1 and difference < 1e-5


def test_two_torchrun_processes_train_a_round_and_resume_it(tmp_path):
    run = tmp_path / "run"

    def torchrun(rounds: int, *extra: str) -> str:
        return run_quietly(torchrun_command(
            "-m", "insactor.cli", "train", "skills", "--clips", "humanoid3d_walk", "--worlds", "2", "--ticks-per-round", "20",
            "--wm-steps", "2", "--policy-steps", "2", "--warm-start-steps", "2", "--collect-workers", "1",
            "--rounds", str(rounds), "--out", str(run), *extra))

    first = torchrun(1)
    assert [json.loads(line)["processes"] for line in first.splitlines() if line.startswith("{")] == [2]
    ckpt = torch.load(run / "checkpoint.pt", weights_only=False)
    assert ckpt["round"] == 1 and len(ckpt["collectors"]) == 2
    second = torchrun(2, "--resume")
    assert "resumed at round 1" in second and "start afresh" not in second
    assert [h["round"] for h in torch.load(run / "checkpoint.pt", weights_only=False)["history"]] == [0, 1]

    messages = []
    config = SkillTrainConfig(clips=("humanoid3d_walk",), worlds=2, ticks_per_round=20, wm_steps=2, policy_steps=2,
                              warm_start_steps=2, rounds=3)
    alone = train(config, run, resume=True, log=messages.append)
    assert alone.round == 3 and alone.history[-1]["processes"] == 1
    assert any("the worlds start afresh" in m for m in messages)
