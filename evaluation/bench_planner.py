"""Planner latency: one 196-frame plan on one onnxruntime thread, text encoder included, with a
waypoint (the model's waypoint guidance) and without one (its guidance), at the model's own DDIM
steps and any others asked for (the measurement of benchmarks/planner_latency.py and `insactor bench`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from insactor.percentiles import percentile_summary
from insactor.planners.sampler import Planner, PlanRequest

INSTRUCTIONS = ("a person walks forward", "someone does a cartwheel", "a person turns left", "dance", "a person runs forward")


def percentiles_ms(samples_ms: np.ndarray | list[float]) -> dict[str, float]:
    """p50, p99 and max of durations in ms, rounded to 0.01 ms."""
    return {f"{k}_ms": v for k, v in percentile_summary(samples_ms, digits=2).items()}


def _plan_ms(planners: list[Planner], k: int, steps: int, waypoint: bool) -> list[float]:
    """Latency (ms) of plan `k` of the benchmark from each planner in turn."""
    request = PlanRequest(INSTRUCTIONS[k % len(INSTRUCTIONS)], waypoints_xy=((2.0, 1.0),) if waypoint else (), seed=k, ddim_steps=steps)
    return [p.plan(request).latency_ms for p in planners]


def planner_latency(model: Path | None = None, plans: int = 30, steps: tuple[int, ...] = (), threads: int = 1,
                    baseline: Path | None = None) -> dict:
    """Per DDIM step count (the model's own and `steps`): latency percentiles of `plans` waypoint
    plans and of `plans` plans without a waypoint (`without_waypoint`), after a warm-up plan, and
    the model's facts. With `baseline`, a second model is timed in the same run, plan by plan in
    turn with the first, and each row gets its figures (`baseline`) and the ratio of the p50s
    (`p50_ratio_to_baseline`)."""
    planners = [Planner(model, threads=threads)] + ([Planner(baseline, threads=threads)] if baseline is not None else [])
    for planner in planners:
        planner.plan(PlanRequest(INSTRUCTIONS[0], ddim_steps=2))
    m = planners[0].manifest
    rows = {}
    for n in sorted({m.ddim_steps, *steps}):
        ms = np.array([_plan_ms(planners, k, n, True) for k in range(plans)])
        free_ms = np.array([_plan_ms(planners, k, n, False) for k in range(plans)])
        rows[str(n)] = {**percentiles_ms(ms[:, 0]), "plans": plans, "without_waypoint": percentiles_ms(free_ms[:, 0])}
        if baseline is not None:
            rows[str(n)]["baseline"] = {**percentiles_ms(ms[:, 1]), "without_waypoint": percentiles_ms(free_ms[:, 1])}
            rows[str(n)]["p50_ratio_to_baseline"] = {
                "waypoint": round(float(np.median(ms[:, 0]) / np.median(ms[:, 1])), 3),
                "without_waypoint": round(float(np.median(free_ms[:, 0]) / np.median(free_ms[:, 1])), 3),
            }
    return {
        "model": str(planners[0].manifest_path), "weights": m.quantization.weights if m.quantization else "float32",
        **({"baseline_model": str(planners[1].manifest_path)} if baseline is not None else {}),
        "plan_frames": m.plan_frames, "model_ddim_steps": m.ddim_steps, "guidance": m.guidance, "waypoint_guidance": m.goal_guidance,
        "denoiser_inputs_per_step": {"waypoint": 1 if m.goal_guidance == 1.0 else 2, "without_waypoint": 1 if m.guidance == 1.0 else 2},
        "onnx_intra_op_threads": threads, "model_corpus_hash": m.corpus_hash, "ddim_steps": rows,
    }
