"""What the safety layer's rate limit on targets costs the skill model, in the simulator on the true
state: the waypoint episodes of `deploy_vs_sim.py` run headless twice, the node's targets sent
unchanged (`unlimited`) and clipped, as `SafetyLayer` clips them on hardware, to within
`max_velocity_rad_s` x the control period of the last target sent (`limited`; the built-in robot
config's limits, the same as the hardware configs'). A model trained under the rate limit
(manifest `max_target_step_rad`) limits its own targets in the node in both rows, so for it the
clip has nothing left to do. `--model` (repeatable) names the skill model folders to compare
(default: the committed full one). Prints one JSON object: per model and row the fall rate and
each episode's fall time (null: no fall).
Run: taskset -c 0 python benchmarks/rate_limit_in_sim.py [--episodes 16] [--model DIR ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from deploy_vs_sim import SQUARE_HALF_M
from planner_quality import WALK_CLIPS
from insactor.controller.commands import committed_skill_folder
from insactor.controller.plan_references import caption_texts
from insactor.controller.skill_model import SkillModel
from insactor.node.backends import SimBackend
from insactor.node.config import NodeConfig
from insactor.node.policy import BoundSkill
from insactor.node.session import NodeOptions, build_node
from insactor.node.telemetry import NullTelemetry
from insactor.robot import load_robot
from insactor.sim.world import World


class RateLimitedSimBackend(SimBackend):
    """The sim world with every target clipped to the joints' rate limit against the last one sent."""

    def __init__(self, world: World):
        super().__init__(world)
        self.max_step_rad = np.array(world.robot.max_target_step_rad)
        self.last_rad = world.data.qpos[world.index.qpos_adr].copy()

    def write(self, targets_rad: np.ndarray) -> None:
        self.last_rad = np.clip(np.asarray(targets_rad, dtype=float), self.last_rad - self.max_step_rad, self.last_rad + self.max_step_rad)
        super().write(self.last_rad)


def run(model: Path, limited: bool, text: str, goal: np.ndarray, seconds: float, seed: int) -> float | None:
    """One headless episode; when it fell (None: it did not)."""
    robot = load_robot()
    world = World(robot)
    world.reset_standing()
    backend = RateLimitedSimBackend(world) if limited else SimBackend(world)
    skill = BoundSkill(SkillModel(model, robot))
    options = NodeOptions(instruction=text, waypoints_xy=(tuple(float(v) for v in goal),), seconds=seconds, seed=seed)
    node = build_node(robot, backend, options, NodeConfig(planner_mode="thread"), skill, NullTelemetry(), log=lambda _m: None)
    try:
        return node.run(seconds).fell_at_s
    finally:
        node.planner.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=6.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", type=Path, action="append", help="skill model folder (repeatable; default: the committed full one)")
    args = parser.parse_args()
    models = args.model or [committed_skill_folder("full")]
    rng = np.random.default_rng(args.seed)
    goals = rng.uniform(-SQUARE_HALF_M, SQUARE_HALF_M, size=(args.episodes, 2))
    texts = caption_texts(list(WALK_CLIPS), args.episodes, heldout=True)
    rows = []
    for model in models:
        row = {"model": str(model), "trained_step": SkillModel(model, load_robot()).max_step_rad is not None}
        for name, limited in (("unlimited", False), ("limited", True)):
            falls = [run(model, limited, text, goal, args.seconds, args.seed + k) for k, (text, goal) in enumerate(zip(texts, goals))]
            row[name] = {"fall_rate": float(np.mean([f is not None for f in falls])),
                         "fell_at_s": [None if f is None else round(f, 3) for f in falls]}
        rows.append(row)
    print(json.dumps({"benchmark": "rate_limit_in_sim", "episodes": args.episodes, "seconds": args.seconds, "models": rows}))


if __name__ == "__main__":
    main()
