"""Skill inference latency: the encoder + decoder (one ONNX call) and the numpy features before it,
on the walk clip (the measurement of benchmarks/skill_latency.py and `insactor bench`)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from insactor.controller.commands import committed_skill_folder
from insactor.controller.reference import TargetParts, reference_from_clip
from insactor.controller.skill_features import body_pos_heading, current_features
from insactor.controller.skill_model import SkillModel
from insactor.datasets.deepmimic import import_clip
from insactor.percentiles import percentile_summary
from insactor.robot import load_robot
from insactor.sim.rotations import heading_angle
from insactor.sim.world import World

WARMUP_CALLS = 100


def skill_latency(model: Path | None = None, calls: int = 5000) -> dict:
    """Percentiles of `calls` skill calls (the first WARMUP_CALLS left out) with the world held at the clip's first frame."""
    robot = load_robot()
    folder = model or committed_skill_folder("full")
    skill = SkillModel(folder, robot)
    world = World(robot)
    ref = reference_from_clip(import_clip("humanoid3d_walk", robot), robot, model=world.model)
    parts = TargetParts.of(ref, world.layout)
    world.reset_to_qpos(ref.qpos[0], ref.qvel[0])
    infer, features = [], []
    for k in range(calls):
        frame = 1 + k % (ref.frames - 2)
        t0 = time.perf_counter()
        q, v = world.robot_coordinates()
        cur = current_features(q, v, body_pos_heading(world))[None]
        tgt = parts.features(frame, q[:2], heading_angle(q[3:7]))[None]
        t1 = time.perf_counter()
        skill.act(cur, tgt)
        t2 = time.perf_counter()
        features.append(t1 - t0)
        infer.append(t2 - t1)
    return {
        "model": str(folder), "variant": skill.manifest.variant, "calls": calls, "intra_op_threads": 1,
        "encoder_decoder_us": percentile_summary(np.asarray(infer[WARMUP_CALLS:]) * 1e6),
        "features_us": percentile_summary(np.asarray(features[WARMUP_CALLS:]) * 1e6),
    }
