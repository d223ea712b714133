"""Benchmark: run-time inference of the skill encoder + decoder (one ONNX call) on one core, as JSON.

Also times the numpy feature computation that precedes each call. Pin to one core with
`taskset -c 0 python benchmarks/skill_latency.py [--model DIR]`.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from insactor.controller.commands import default_skill_folder
from insactor.controller.reference import TargetParts, reference_from_clip
from insactor.controller.skill_features import body_pos_heading, current_features
from insactor.controller.skill_model import SkillModel
from insactor.datasets.deepmimic import import_clip
from insactor.robot import load_robot
from insactor.sim.rotations import heading_angle
from insactor.sim.world import World


def percentiles_us(samples_s: list[float]) -> dict[str, float]:
    us = np.asarray(samples_s) * 1e6
    return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=default_skill_folder("full"))
    parser.add_argument("--calls", type=int, default=5000)
    args = parser.parse_args()
    robot = load_robot()
    model = SkillModel(args.model, robot)
    world = World(robot)
    ref = reference_from_clip(import_clip("humanoid3d_walk", robot), robot, model=world.model)
    parts = TargetParts.of(ref, world.layout)
    world.reset_to_qpos(ref.qpos[0], ref.qvel[0])
    infer, features = [], []
    for k in range(args.calls):
        frame = 1 + k % (ref.frames - 2)
        t0 = time.perf_counter()
        q, v = world.data.qpos[:35], world.data.qvel[:34]
        cur = current_features(q, v, body_pos_heading(world))[None]
        tgt = parts.features(frame, q[:2], heading_angle(q[3:7]))[None]
        t1 = time.perf_counter()
        model.act(cur, tgt)
        t2 = time.perf_counter()
        features.append(t1 - t0)
        infer.append(t2 - t1)
    print(json.dumps({
        "benchmark": "skill_latency", "model": str(args.model), "variant": model.manifest.variant,
        "calls": args.calls, "intra_op_threads": 1,
        "encoder_decoder_us": percentiles_us(infer[100:]), "features_us": percentiles_us(features[100:]),
    }))


if __name__ == "__main__":
    main()
