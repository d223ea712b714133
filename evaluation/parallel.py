"""Episodes run in parallel across worker processes, in order, with a progress bar on stderr.

Each worker process loads its models once (`episodes.Resources`); with one worker the episodes run
in this process. Results do not depend on the worker count: every episode is seeded by its spec,
and the headless node installs plans at fixed simulated times."""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from typing import Iterable, TextIO

from insactor.evaluation.episodes import EpisodeResult, EpisodeSpec, Resources, run_episode
from insactor.robot import load_robot

_resources: dict[str | None, Resources] = {}
"""This process's loaded models, per robot config path."""


def default_workers() -> int:
    """The cores this process may run on (taskset/affinity respected)."""
    return len(os.sched_getaffinity(0))


class ProgressBar:
    """A one-line text progress bar: done/total, elapsed and estimated time left."""

    WIDTH = 30

    def __init__(self, total: int, label: str, stream: TextIO | None = sys.stderr):
        self.total = total
        self.label = label
        self.stream = stream
        self.done = 0
        self.started_s = time.perf_counter()

    def advance(self) -> None:
        """One more item done; redraws the bar."""
        self.done += 1
        if self.stream is None:
            return
        elapsed_s = time.perf_counter() - self.started_s
        left_s = elapsed_s / self.done * (self.total - self.done)
        filled = int(self.WIDTH * self.done / max(self.total, 1))
        end = "\n" if self.done == self.total else ""
        self.stream.write(f"\r{self.label} [{'#' * filled}{'.' * (self.WIDTH - filled)}] {self.done}/{self.total} "
                          f"{elapsed_s:.0f} s, {left_s:.0f} s left{end}")
        self.stream.flush()


def _worker_episode(spec: EpisodeSpec) -> EpisodeResult:
    if spec.robot_path not in _resources:
        _resources[spec.robot_path] = Resources(load_robot(spec.robot_path))
    return run_episode(spec, _resources[spec.robot_path])


def run_episodes(specs: Iterable[EpisodeSpec], workers: int, label: str = "episodes",
                 stream: TextIO | None = sys.stderr) -> list[EpisodeResult]:
    """Run every spec; results in the order of `specs`."""
    specs = list(specs)
    bar = ProgressBar(len(specs), label, stream)
    results = []
    workers = min(workers, len(specs))
    if workers <= 1:
        for spec in specs:
            results.append(_worker_episode(spec))
            bar.advance()
        return results
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        for result in pool.imap(_worker_episode, specs):
            results.append(result)
            bar.advance()
    return results
