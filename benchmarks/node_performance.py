"""Node performance on MuJoCo, printing one JSON object.

Parts (`--parts`, default all):
- `headless`: node speed vs real time, with the planner on the same core (the headless node waits
  for each plan at its due tick) and of the loop alone (that waiting taken out);
- `paced`: skill-tick lateness at the 30 Hz skill rate, paced, the planner replanning every
  `--every-s` (a new instruction each time);
- `inner`: the same with an inner loop at `--inner-hz` (skill and inner-tick lateness);
- `modes`: the `inner` run with the planner in a process and in a thread.
Plan latency is as the node sees it (request sent to result polled). Paced runs pin the loop to
`--cpu` and ask for SCHED_FIFO. Run it as `taskset -c 1 python benchmarks/node_performance.py`.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from insactor.controller.commands import default_skill_folder
from insactor.controller.skill_model import SkillModel
from insactor.node.backends import SimBackend
from insactor.node.config import NodeConfig
from insactor.node.messages import Instruction
from insactor.node.realtime import prepare_realtime, restore_normal_scheduling
from insactor.node.session import NodeOptions, build_node, open_telemetry, standing_qpos
from insactor.robot import load_robot
from insactor.sim.world import World

TEXTS = ("walk like a zombie", "a person walks forward", "someone runs", "a person turns left while walking",
         "a person jumps", "walk backwards slowly")


def feeder(node, inputs_every_ticks: int, texts=TEXTS):
    """An on_tick hook that gives the node a new instruction every `inputs_every_ticks` ticks (node time)."""
    count = [0]

    def hook() -> bool:
        if node.tick > 0 and node.tick % inputs_every_ticks == 0:
            count[0] += 1
            node.inputs.put(Instruction(texts[count[0] % len(texts)]))
        return True

    hook.count = count
    return hook


def run_node(mode: str, seconds: float, every_s: float, inner_hz: float | None, realtime: bool, cpu: int | None,
             log_path=None, on_start=None) -> dict:
    """One run of the node on MuJoCo with a new instruction every `every_s` of node time."""
    import queue

    robot = load_robot()
    world = World(robot)
    world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
    config = NodeConfig(planner_mode=mode, inner_hz=inner_hz, realtime=realtime, overrun_storm=(10**9, 30))
    telemetry = open_telemetry(log_path)
    node = build_node(robot, SimBackend(world), NodeOptions(instruction=TEXTS[0], seconds=seconds), config,
                      SkillModel(default_skill_folder("full"), robot), telemetry, inputs=queue.SimpleQueue(), log=lambda m: None)
    hook = feeder(node, int(round(every_s * robot.control_hz)))
    node.on_tick = hook if on_start is None else on_start(node, hook)
    notes = prepare_realtime(cpu) if realtime else []
    started = time.perf_counter()
    try:
        stats = node.run(seconds)
    finally:
        wall_s = time.perf_counter() - started
        if realtime:
            restore_normal_scheduling()
        node.planner.close()
        telemetry.close()
    out = {
        "planner_mode": mode, "realtime": realtime, "inner_hz": inner_hz, "notes": notes, "ticks": stats.ticks,
        "sim_s": round(stats.ticks * robot.control_dt_s, 3), "wall_s": round(wall_s, 3),
        "realtime_factor": round(stats.ticks * robot.control_dt_s / wall_s, 2),
        "instructions": hook.count[0] + 1, "replans": stats.replans, "plans_installed": stats.plans_installed,
        "plan_latency_ms": _pcts(stats.plan_latency_ms), "planner_compute_ms": _pcts(stats.planner_ms),
        "policy_us": _hist(stats.policy),
    }
    if realtime:
        out.update({"loop_late_us": _hist(stats.loop_late), "missed_deadlines": stats.missed_deadlines})
        if inner_hz:
            out.update({"inner_late_us": _hist(stats.inner_late), "inner_missed": stats.inner_missed})
    else:
        loop_s = wall_s - stats.plan_wait_s
        out.update({"plan_wait_s": round(stats.plan_wait_s, 3), "loop_only_realtime_factor": round(stats.ticks * robot.control_dt_s / loop_s, 2)})
    out["_node"] = node
    return out


def _hist(h) -> dict | None:
    s = h.summary()
    return None if s is None else {**s, "max": round(h.max_us, 1)}


def _pcts(values) -> dict | None:
    if not values:
        return None
    return {"p50": round(float(np.percentile(values, 50)), 1), "p99": round(float(np.percentile(values, 99)), 1),
            "max": round(float(np.max(values)), 1)}


def _public(result: dict) -> dict:
    return {k: v for k, v in result.items() if not k.startswith("_")}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parts", nargs="+", default=["headless", "paced", "inner", "modes"], choices=["headless", "paced", "inner", "modes"])
    p.add_argument("--headless-s", type=float, default=60.0, help="simulated seconds of the headless run")
    p.add_argument("--paced-s", type=float, default=30.0, help="seconds of each paced run")
    p.add_argument("--every-s", type=float, default=1.0, help="a new instruction this often in paced runs (s)")
    p.add_argument("--headless-every-s", type=float, default=5.0, help="a new instruction this often in the headless run (s)")
    p.add_argument("--inner-hz", type=float, default=480.0)
    p.add_argument("--cpu", type=int, default=1)
    args = p.parse_args()
    out = {"cpus": sorted(os.sched_getaffinity(0)), "load_avg_before": round(os.getloadavg()[0], 2)}
    if "headless" in args.parts:
        out["headless"] = _public(run_node("process", args.headless_s, args.headless_every_s, None, False, None))
    if "paced" in args.parts:
        out["paced"] = _public(run_node("process", args.paced_s, args.every_s, None, True, args.cpu))
    if "inner" in args.parts:
        out["inner"] = _public(run_node("process", args.paced_s, args.every_s, args.inner_hz, True, args.cpu))
    if "modes" in args.parts:
        out["modes"] = {m: _public(run_node(m, args.paced_s, args.every_s, args.inner_hz, True, args.cpu)) for m in ("process", "thread")}
    out["load_avg_after"] = round(os.getloadavg()[0], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
