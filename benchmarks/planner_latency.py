"""Latency of one 196-frame plan on one core (text encoder included), p50/p99, for 10, 20 and 50 DDIM steps.

Prints one JSON object. Usage: python benchmarks/planner_latency.py [--model models/planner] [--plans 30]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import numpy as np

from insactor.planners.sampler import Planner, PlanRequest

INSTRUCTIONS = ("a person walks forward", "someone does a cartwheel", "a person turns left", "dance", "a person runs forward")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=None, help="planner manifest or folder (default: models/planner)")
    parser.add_argument("--plans", type=int, default=30, help="timed plans per step count")
    parser.add_argument("--steps", type=int, nargs="+", default=[10, 20, 50])
    parser.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads")
    args = parser.parse_args()
    planner = Planner(args.model, threads=args.threads)
    planner.plan(PlanRequest(INSTRUCTIONS[0], ddim_steps=2))
    rows = {}
    for steps in args.steps:
        ms = []
        for k in range(args.plans):
            plan = planner.plan(PlanRequest(INSTRUCTIONS[k % len(INSTRUCTIONS)], waypoints_xy=((2.0, 1.0),), seed=k, ddim_steps=steps))
            ms.append(plan.latency_ms)
        rows[str(steps)] = {
            "p50_ms": round(float(np.percentile(ms, 50)), 2),
            "p99_ms": round(float(np.percentile(ms, 99)), 2),
            "max_ms": round(float(np.max(ms)), 2),
            "plans": args.plans,
        }
    m = planner.manifest
    print(
        json.dumps(
            {
                "benchmark": "planner_latency",
                "plan_frames": m.plan_frames,
                "guidance": m.guidance,
                "denoiser_calls_per_step": 1 if m.guidance == 1.0 else "1 (batch of 2: conditional + unconditional)",
                "onnx_intra_op_threads": args.threads,
                "model_corpus_hash": m.corpus_hash,
                "cpu": platform.processor() or platform.machine(),
                "cpus_visible": os.cpu_count(),
                "ddim_steps": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
