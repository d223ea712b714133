"""The emulated hardware path against the simulator on the same episodes, printing one JSON object.

Each episode is the waypoint protocol's (start standing at the origin, one goal uniform in the
6 x 6 m square, a walking caption, training and held-out in turn, `--seconds` of node time; on the
OP3, `--robot op3`, the square and the success radius scaled to its size as in `eval waypoint`)
run in each row, each a fresh `insactor` process with the robot's committed models:
- `sim`: `insactor sim` (the policy sees MuJoCo's true state);
- `deploy_dynamixel` (and for the humanoid `deploy_can`): `insactor deploy --emulate --arm` on the
  hardware configs (the policy sees the state estimator's state, from the emulated buses and the
  emulated IMU, the WitMotion or the OpenCR, through the safety layer; the start-up in the gantry
  first).
Per row: episodes, fall rate, success rate (final pelvis within the success radius of the goal),
the median distance to the goal at the end, and per episode the caption, goal, fall time and end
distance.
`--max-velocity-rad-s V` runs the deploys on copies of the hardware configs with every joint's
`max_velocity_rad_s` (the safety layer's rate limit on targets) set to V, to measure what that
limit costs. `--true-root` adds the two deploy rows again with `--true-root-state` (the policy
sees the emulated robot's true root instead of the estimator's), to measure what the estimator
costs. `--skills DIR` runs every row with that skill model instead of the committed one (e.g.
a no-latent model), `--open-loop-pd` with the open-loop PD baseline in the skill model's place.
Run: taskset -c 1 python benchmarks/deploy_vs_sim.py [--robot humanoid|op3] [--episodes 16] [--seconds 6.5] [--seed 0]
[--max-velocity-rad-s V] [--true-root] [--skills DIR | --open-loop-pd]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from insactor.controller.plan_references import caption_texts
from insactor.evaluation.episodes import success_radius_m
from insactor.evaluation.waypoint import SQUARE_HALF_M
from insactor.robot import builtin_robot_path, load_robot
from insactor.sim.standing import size_scale
from planner_quality import WALK_CLIPS

HARDWARE_CONFIGS = {"humanoid": {"deploy_dynamixel": "humanoid_dynamixel", "deploy_can": "humanoid_can"},
                    "op3": {"deploy_dynamixel": "op3_dynamixel"}}
"""The built-in hardware configs of each simulated robot config, by row."""


def rows(robot: str, config_dir: Path, controller: list[str], true_root: bool) -> dict[str, list[str]]:
    """The command of each row, deploys on the hardware configs in `config_dir`, with the
    `controller` options, and with `true_root` the deploys again on the true root state."""
    deploys = {row: ["deploy", "--robot", str(config_dir / f"{name}.toml"), "--emulate", "--arm", *controller]
               for row, name in HARDWARE_CONFIGS[robot].items()}
    if true_root:
        deploys.update({f"{row}_true_root": [*command, "--true-root-state"] for row, command in list(deploys.items())})
    return {"sim": ["sim", "--robot", str(builtin_robot_path(robot)), "--headless", *controller], **deploys}


def configs_with_max_velocity(robot: str, out_dir: Path, max_velocity_rad_s: float) -> Path:
    """Copies of the hardware configs (and a MJCF beside them) in `out_dir` with every joint's rate limit set."""
    for name in HARDWARE_CONFIGS[robot].values():
        source = builtin_robot_path(name)
        text = re.sub(r"(?m)^max_velocity_rad_s = .*$", f"max_velocity_rad_s = {max_velocity_rad_s}", source.read_text())
        (out_dir / f"{name}.toml").write_text(text)
        for mjcf in source.parent.glob("*.xml"):
            shutil.copy(mjcf, out_dir / mjcf.name)
    return out_dir


def run(command: list[str], text: str, goal: np.ndarray, seconds: float, seed: int) -> dict:
    """One episode of one row: the CLI's JSON (last line of stdout)."""
    cmd = [sys.executable, "-m", "insactor.cli", *command, text, f"--waypoint={goal[0]:.3f},{goal[1]:.3f}",
           "--seconds", str(seconds), "--seed", str(seed), "--json"]
    done = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=6.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-velocity-rad-s", type=float, default=None)
    parser.add_argument("--true-root", action="store_true", help="also run the deploys on the true root state")
    controller = parser.add_mutually_exclusive_group()
    controller.add_argument("--skills", type=Path, help="skill model folder (default: the robot's committed full model)")
    controller.add_argument("--open-loop-pd", action="store_true", help="the open-loop PD baseline in the skill model's place")
    parser.add_argument("--robot", choices=sorted(HARDWARE_CONFIGS), default="humanoid", help="the built-in robot")
    args = parser.parse_args()
    scratch = tempfile.TemporaryDirectory()
    config_dir = builtin_robot_path(args.robot).parent
    if args.max_velocity_rad_s is not None:
        config_dir = configs_with_max_velocity(args.robot, Path(scratch.name), args.max_velocity_rad_s)
    robot = load_robot(builtin_robot_path(args.robot))
    half_m, radius_m = SQUARE_HALF_M * size_scale(robot), success_radius_m(robot)
    rng = np.random.default_rng(args.seed)
    goals = rng.uniform(-half_m, half_m, size=(args.episodes, 2))
    texts = caption_texts(list(WALK_CLIPS), args.episodes, heldout=True)
    results = {}
    controller = (["--open-loop-pd"] if args.open_loop_pd else
                  ["--skills", str(args.skills.resolve())] if args.skills is not None else [])
    for row, command in rows(args.robot, config_dir, controller, args.true_root).items():
        episodes = []
        for k, (text, goal) in enumerate(zip(texts, goals)):
            out = run(command, text, goal, args.seconds, args.seed + k)
            episodes.append({"text": text, "goal_xy": [round(float(v), 3) for v in goal], "fell_at_s": out["fell_at_s"],
                             "goal_error_m": round(float(np.linalg.norm(np.asarray(out["final_root_xy"]) - goal)), 3)})
            print(f"{row} {k}: {episodes[-1]}", file=sys.stderr, flush=True)
        errors = [e["goal_error_m"] for e in episodes]
        results[row] = {
            "episodes": len(episodes),
            "fall_rate": float(np.mean([e["fell_at_s"] is not None for e in episodes])),
            "success_rate": float(np.mean([e < radius_m for e in errors])),
            "goal_error_m_median": round(float(np.median(errors)), 3),
            "per_episode": episodes,
        }
    scratch.cleanup()
    print(json.dumps({"benchmark": "deploy_vs_sim", "robot": robot.name, "square_half_m": round(half_m, 4),
                      "success_radius_m": round(radius_m, 4), "seconds": args.seconds, "seed": args.seed,
                      "max_velocity_rad_s": args.max_velocity_rad_s, "skills": None if args.skills is None else str(args.skills), "open_loop_pd": args.open_loop_pd,
                      **results}))


if __name__ == "__main__":
    main()
