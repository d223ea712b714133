"""Planner latency: one 196-frame plan on one onnxruntime thread, text encoder included, with a
waypoint (the model's waypoint guidance) and without one (its guidance) (the measurement of
benchmarks/planner_latency.py and `insactor bench`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from insactor.planners.sampler import Planner, PlanRequest

INSTRUCTIONS = ("a person walks forward", "someone does a cartwheel", "a person turns left", "dance", "a person runs forward")


def percentiles_ms(samples_ms: list[float]) -> dict[str, float]:
    """p50, p99 and max of durations in ms, rounded to 0.01 ms."""
    return {"p50_ms": round(float(np.percentile(samples_ms, 50)), 2), "p99_ms": round(float(np.percentile(samples_ms, 99)), 2),
            "max_ms": round(float(np.max(samples_ms)), 2)}


def planner_latency(model: Path | None = None, plans: int = 30, steps: tuple[int, ...] = (10,), threads: int = 1) -> dict:
    """Per DDIM step count: latency percentiles of `plans` waypoint plans and of `plans` plans
    without a waypoint (`without_waypoint`), after a warm-up plan, and the model's facts."""
    planner = Planner(model, threads=threads)
    planner.plan(PlanRequest(INSTRUCTIONS[0], ddim_steps=2))
    rows = {}
    for n in steps:
        ms = [planner.plan(PlanRequest(INSTRUCTIONS[k % len(INSTRUCTIONS)], waypoints_xy=((2.0, 1.0),), seed=k, ddim_steps=n)).latency_ms
              for k in range(plans)]
        free_ms = [planner.plan(PlanRequest(INSTRUCTIONS[k % len(INSTRUCTIONS)], seed=k, ddim_steps=n)).latency_ms for k in range(plans)]
        rows[str(n)] = {**percentiles_ms(ms), "plans": plans, "without_waypoint": percentiles_ms(free_ms)}
    m = planner.manifest
    return {
        "plan_frames": m.plan_frames, "guidance": m.guidance, "waypoint_guidance": m.goal_guidance,
        "denoiser_inputs_per_step": {"waypoint": 1 if m.goal_guidance == 1.0 else 2, "without_waypoint": 1 if m.guidance == 1.0 else 2},
        "onnx_intra_op_threads": threads, "model_corpus_hash": m.corpus_hash, "ddim_steps": rows,
    }
