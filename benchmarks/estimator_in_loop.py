"""The skill model on the estimator's state: how far the sim node walks when the policy sees what
`deploy` would give it, instead of MuJoCo's true state. Prints one JSON object.

Rows (one headless run each, "a person walks forward", the committed models):
- true: the sim node as `insactor sim` runs it;
- estimated: the policy and the planner's history get `StateEstimator`'s state, fed the true
  joints and the simulated IMU (so only the estimator differs from `true`);
- estimated_true_velocity: the same with the estimate's root linear velocity replaced by the true one.
Each row: ticks run (the run ends at a fall), when it fell (null: it did not), how far the root got.
Run: taskset -c 0 python benchmarks/estimator_in_loop.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import json

import mujoco
import numpy as np

from insactor.controller.commands import committed_skill_folder
from insactor.controller.skill_model import SkillModel
from insactor.hal.interface import JointState
from insactor.node.backends import Measured, SimBackend
from insactor.node.config import NodeConfig
from insactor.node.estimator import StateEstimator
from insactor.node.features import current_features
from insactor.node.policy import BoundSkill
from insactor.node.session import NodeOptions, build_node
from insactor.node.telemetry import NullTelemetry
from insactor.robot import load_robot
from insactor.sim.world import World

TEXT = "a person walks forward"


class EstimatedSimBackend(SimBackend):
    """The sim world, read through the state estimator (true fall test, true physics)."""

    estimated = True

    def __init__(self, world: World, true_velocity: bool):
        super().__init__(world)
        self.estimator = StateEstimator(world.robot)
        self.true_velocity = true_velocity

    def read(self) -> Measured:
        data, index = self.world.data, self.world.index
        mujoco.mj_forward(self.world.model, data)
        joints = JointState(data.qpos[index.qpos_adr].copy(), data.qvel[index.qvel_adr].copy(), 0.0)
        est = self.estimator.update(joints, self.joints.read_imu())
        qpos, qvel = est.qpos, est.qvel
        if self.true_velocity:
            qvel = qvel.copy()
            qvel[0:3] = data.qvel[0:3]
            self.estimator.data.qvel[0:3] = qvel[0:3]
        xpos = self.estimator.data.xpos[self.estimator.index.body_ids]
        return Measured(qpos, qvel, current_features(qpos, qvel, xpos), self.world.fall_status())


def run(row: str, seconds: float) -> dict:
    robot = load_robot()
    world = World(robot)
    world.reset_standing()
    backend = SimBackend(world) if row == "true" else EstimatedSimBackend(world, row == "estimated_true_velocity")
    skill = BoundSkill(SkillModel(committed_skill_folder("full"), robot))
    options = NodeOptions(instruction=TEXT, waypoints_xy=(), seconds=seconds, seed=0)
    node = build_node(robot, backend, options, NodeConfig(planner_mode="thread"), skill, NullTelemetry(), log=lambda _m: None)
    try:
        stats = node.run(seconds)
    finally:
        node.planner.close()
    return {"ticks": stats.ticks, "fell_at_s": stats.fell_at_s, "root_distance_m": round(float(np.linalg.norm(world.root_xy())), 2)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    rows = {row: run(row, args.seconds) for row in ("true", "estimated", "estimated_true_velocity")}
    print(json.dumps({"benchmark": "estimator_in_loop", "text": TEXT, "seconds": args.seconds, **rows}))


if __name__ == "__main__":
    main()
