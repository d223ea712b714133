"""Latency of one 196-frame plan on one core (text encoder included), p50/p99, at the model's own DDIM
steps and at 10, 20 and 50: waypoint plans (the model's waypoint guidance) and, under `without_waypoint`, plans without one.

With --baseline a second model (e.g. the float32 planner against its int8 copy) is timed in the
same run, plan by plan in turn with the first, and each row gets the ratio of the p50s.

Prints one JSON object. Usage: python benchmarks/planner_latency.py [--model models/planner] [--plans 30] [--baseline DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

from insactor.evaluation.bench_planner import planner_latency


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=None, help="planner manifest or folder (default: models/planner)")
    parser.add_argument("--plans", type=int, default=30, help="timed plans per step count")
    parser.add_argument("--steps", type=int, nargs="+", default=[10, 20, 50], help="DDIM step counts timed beside the model's own")
    parser.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads")
    parser.add_argument("--baseline", type=Path, default=None, help="a second planner manifest or folder timed in the same run")
    args = parser.parse_args()
    result = planner_latency(args.model, args.plans, tuple(args.steps), args.threads, args.baseline)
    rows = result.pop("ddim_steps")
    print(json.dumps({"benchmark": "planner_latency", **result, "cpu": platform.processor() or platform.machine(),
                      "cpus_visible": os.cpu_count(), "ddim_steps": rows}))


if __name__ == "__main__":
    main()
