"""Loop lateness with the planner in a child process vs in a thread, paced at the 30 Hz skill rate
with an inner loop, and a new instruction every `--every-s` seconds so the planner is always busy.

Prints one JSON object: per mode, skill-tick and inner-tick lateness p50/p99/max (us), missed
deadlines, plans installed, plan latency as the node sees it. Run it pinned, e.g.
`taskset -c 1 python benchmarks/node_planner_mode.py` (the planner then shares the loop's core)."""

from __future__ import annotations

import argparse
import json
import os
import queue
import threading
import time

import numpy as np

from insactor.controller.commands import default_skill_folder
from insactor.controller.skill_model import SkillModel
from insactor.node.backends import SimBackend
from insactor.node.config import NodeConfig
from insactor.node.messages import Instruction
from insactor.node.realtime import prepare_realtime, restore_normal_scheduling
from insactor.node.session import NodeOptions, build_node, standing_qpos
from insactor.node.telemetry import NullTelemetry
from insactor.robot import load_robot
from insactor.sim.world import World

TEXTS = ("walk like a zombie", "a person walks forward", "someone runs", "a person turns left while walking")


def run_mode(mode: str, seconds: float, every_s: float, inner_hz: float | None, cpu: int | None) -> dict:
    """One paced run of the node on MuJoCo with the planner in `mode`."""
    robot = load_robot()
    world = World(robot)
    world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
    inputs: queue.SimpleQueue = queue.SimpleQueue()
    config = NodeConfig(planner_mode=mode, inner_hz=inner_hz, realtime=True, overrun_storm=(10**9, 30))
    options = NodeOptions(instruction=TEXTS[0], seconds=seconds)
    node = build_node(robot, SimBackend(world), options, config, SkillModel(default_skill_folder("full"), robot),
                      NullTelemetry(), inputs=inputs, log=lambda m: None)
    notes = prepare_realtime(cpu)
    stop = threading.Event()

    def feed() -> None:
        k = 1
        while not stop.wait(every_s):
            inputs.put(Instruction(TEXTS[k % len(TEXTS)]))
            k += 1

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        stats = node.run(seconds)
    finally:
        stop.set()
        node.planner.close()
    late, inner = stats.loop_late, stats.inner_late
    restore_normal_scheduling()
    return {
        "notes": notes,
        "ticks": stats.ticks,
        "loop_late_us": {**late.summary(), "max": round(late.max_us, 1)},
        "inner_late_us": {**inner.summary(), "max": round(inner.max_us, 1)} if inner_hz else None,
        "missed_deadlines": stats.missed_deadlines,
        "inner_missed": stats.inner_missed if inner_hz else None,
        "plans_installed": stats.plans_installed,
        "replans": stats.replans,
        "plan_latency_ms": {"p50": round(float(np.percentile(stats.plan_latency_ms, 50)), 1),
                            "p99": round(float(np.percentile(stats.plan_latency_ms, 99)), 1)} if stats.plan_latency_ms else None,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--every-s", type=float, default=1.0, help="a new instruction this often (s)")
    p.add_argument("--inner-hz", type=float, default=480.0, help="inner loop rate (0: none)")
    p.add_argument("--modes", nargs="+", default=["process", "thread"])
    p.add_argument("--cpu", type=int, default=1, help="pin the loop to this CPU and ask for SCHED_FIFO (default: %(default)s)")
    args = p.parse_args()
    started = time.time()
    out = {"seconds": args.seconds, "every_s": args.every_s, "inner_hz": args.inner_hz or None,
           "cpus": sorted(os.sched_getaffinity(0)), "load_avg_before": os.getloadavg()[0]}
    for mode in args.modes:
        out[mode] = run_mode(mode, args.seconds, args.every_s, args.inner_hz or None, args.cpu)
    out["wall_s"] = round(time.time() - started, 1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
