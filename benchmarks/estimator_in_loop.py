"""The skill model on the estimator's state: how far the sim node walks when the policy sees what
`deploy` would give it, instead of MuJoCo's true state. Prints one JSON object.

Rows (one headless run each, "a person walks forward", the committed models, the MuJoCo HAL under
the safety layer as in `insactor sim`):
- true: the sim node as `insactor sim` runs it (node.backends.WorldState);
- estimated: the policy and the planner's history get `StateEstimator`'s state, fed the MuJoCo HAL's
  joints and the simulated IMU (node.backends.EstimatedState: only the estimator differs from `true`);
- estimated_true_root: the same with the root's pose and velocity replaced by the true ones (what
  `deploy --emulate --true-root-state` does on the emulated buses).
Each row: ticks run (the run ends at a fall), when it fell (null: it did not), how far the root got.
Run: taskset -c 0 python benchmarks/estimator_in_loop.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from insactor.controller.commands import committed_skill_folder
from insactor.controller.skill_model import SkillModel
from insactor.hal.mujoco_backend import armed_in_simulation
from insactor.node.backends import EstimatedState, HalBackend, WorldState
from insactor.node.config import NodeConfig
from insactor.node.estimator import StateEstimator
from insactor.node.policy import BoundSkill
from insactor.node.session import NodeOptions, build_node
from insactor.node.telemetry import NullTelemetry
from insactor.robot import load_robot
from insactor.sim.world import World

TEXT = "a person walks forward"


def _true_root(world: World):
    layout = world.layout
    return lambda: (world.data.qpos[layout.root_qpos].copy(), world.data.qvel[layout.root_qvel].copy())


def run(row: str, seconds: float) -> dict:
    robot = load_robot()
    world = World(robot)
    world.reset_standing()
    if row == "true":
        state = WorldState(world)
    else:
        state = EstimatedState(StateEstimator(robot), _true_root(world) if row == "estimated_true_root" else None)
    backend = HalBackend(armed_in_simulation(world), state, world.advance)
    skill = BoundSkill(SkillModel(committed_skill_folder("full"), robot))
    options = NodeOptions(instruction=TEXT, waypoints_xy=(), seconds=seconds, seed=0)
    node = build_node(robot, backend, options, NodeConfig(planner_mode="thread"), skill, NullTelemetry(), log=lambda _m: None)
    try:
        stats = node.run(seconds)
    finally:
        backend.close()
        node.planner.close()
    return {"ticks": stats.ticks, "fell_at_s": stats.fell_at_s, "root_distance_m": round(float(np.linalg.norm(world.root_xy())), 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    rows = {row: run(row, args.seconds) for row in ("true", "estimated", "estimated_true_root")}
    print(json.dumps({"benchmark": "estimator_in_loop", "text": TEXT, "seconds": args.seconds, **rows}))


if __name__ == "__main__":
    main()
