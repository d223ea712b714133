"""Benchmark: headless simulation speed of physics + PD (clip baseline) on one core, printed as JSON.

Runs `insactor sim --clip humanoid3d_walk --seconds S --headless` in-process R times, each from the
clip's first frame, and reports the realtime factor's median and p99-slowest (1st percentile)
together with the per-tick wall time. Pin it to one core with `taskset -c 0`.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from insactor.datasets.deepmimic import import_clip
from insactor.percentiles import percentile_summary
from insactor.robot import load_robot
from insactor.sim.clip_baseline import ClipTrackingBaseline
from insactor.sim.runner import RunOptions, make_world, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--perturb", action="store_true")
    args = parser.parse_args()
    robot = load_robot()
    clip = import_clip("humanoid3d_walk", robot)
    factors, tick_us = [], []
    for seed in range(args.repeats):
        options = RunOptions(seconds=args.seconds, seed=seed, perturb=args.perturb)
        world = make_world(robot, options)
        world.reset_to_qpos(clip.qpos[0], clip.qvel[0])
        started = time.perf_counter()
        summary = run(robot, world, ClipTrackingBaseline(clip, world.index.qpos_adr), options)
        wall_s = time.perf_counter() - started
        factors.append(summary.sim_seconds / wall_s)
        tick_us.append(wall_s / summary.ticks * 1e6)
    print(json.dumps({
        "benchmark": "sim_speed",
        "controller": "baseline:open-loop-pd:humanoid3d_walk",
        "control_hz": robot.control_hz,
        "physics_substeps": robot.physics_substeps,
        "sim_seconds_per_run": args.seconds,
        "runs": args.repeats,
        "perturb": args.perturb,
        "cpu_affinity": sorted(os.sched_getaffinity(0)),
        "realtime_factor": {"median": float(np.median(factors)), "p99_slowest": float(np.percentile(factors, 1))},
        "tick_wall_us": percentile_summary(tick_us, with_max=False),
    }))


if __name__ == "__main__":
    main()
