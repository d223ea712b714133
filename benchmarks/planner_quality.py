"""Kinematic quality of waypoint plans against the real clips (issue 4, item 8b).

Goals are drawn uniformly in a 6 x 6 m square around the start, as in the paper's waypoint test;
the instruction is a walking one. Inpainting pins the goal, so the question is whether the plan
gets there plausibly: root speed p99 against the corpus's range, foot skating and floor
penetration against the real clips', and whether the body itself walks there: the end of the root's
own velocity integrated from the start (`velocity_path_xy`) against the goal. Samplers on the
same goals and seeds: the default (smooth inpainting, the body velocities shifted at every step so
the body walks to the goal, frames whose foot goes through the floor raised out of it, then the
root path rebuilt from the standing feet), the same not lifted, the same with the root path rebuilt
from the root's velocity, lifted and not, and, with the
root from the velocity and not lifted: without the walking, smooth inpainting keeping the
network's root, and hard inpainting (known entries overwritten only).
Prints one JSON object.
Usage: python benchmarks/planner_quality.py [--model models/planner] [--goals 200] [--steps 10] [--guidance G]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from insactor.percentiles import percentile_summary
from insactor.planners.corpus import deepmimic_clips
from insactor.planners.kinematics import kinematic_stats, velocity_path_xy
from insactor.planners.sampler import Planner, PlanRequest, SamplerConfig

WALK_CLIPS = ("humanoid3d_walk", "walker_0walk_forward", "walker_turn_left0", "walker_turn_left1", "walker_turn_right0", "walker_turn_right1")
SQUARE_HALF_M = 3.0


def summary(stats: list) -> dict:
    """Mean of skating, contact share and penetration; p99 root speed and heading step taken as the max of per-sequence p99s."""
    return {
        "root_speed_p99_m_s": round(max(s.root_speed_p99_m_s for s in stats), 4),
        "heading_step_p99_deg": round(max(s.heading_step_p99_deg for s in stats), 3),
        "foot_skate_m_s": round(float(np.mean([s.foot_skate_m_s for s in stats])), 4),
        "contact_fraction": round(float(np.mean([s.contact_fraction for s in stats])), 3),
        "penetration_mean_m": round(float(np.mean([s.penetration_mean_m for s in stats])), 5),
        "penetration_max_m": round(max(s.penetration_max_m for s in stats), 4),
    }


def percentiles(values: list[float]) -> dict[str, float]:
    """Median and p90 (rounded)."""
    return percentile_summary(values, digits=3, percentiles=(50, 90), with_max=False)


def largest_root_step_m(states: np.ndarray) -> float:
    """The largest root x, y displacement between two consecutive frames (a jump shows here)."""
    return float(np.max(np.linalg.norm(np.diff(states[:, :2], axis=0), axis=1)))


MODES = {
    "plans": SamplerConfig(),
    "plans_not_lifted": SamplerConfig(lift_feet_onto_floor=False),
    "plans_root_from_velocity": SamplerConfig(root_from_feet=False),
    "plans_root_from_velocity_not_lifted": SamplerConfig(root_from_feet=False, lift_feet_onto_floor=False),
    "plans_without_walking_to_goal": SamplerConfig(walk_to_goal=False, root_from_feet=False, lift_feet_onto_floor=False),
    "plans_network_root": SamplerConfig(root_from_velocity=False, walk_to_goal=False, root_from_feet=False, lift_feet_onto_floor=False),
    "plans_hard_inpainting": SamplerConfig(smooth_inpainting=False, root_from_velocity=False, walk_to_goal=False, root_from_feet=False,
                                           lift_feet_onto_floor=False),
}
"""Sampler settings compared."""


def plan_goals(planner: Planner, goals: np.ndarray, text: str, steps: int | None, guidance: float | None) -> list:
    """One waypoint plan per goal, seed k for goal k."""
    return [planner.plan(PlanRequest(text, waypoints_xy=(tuple(g),), seed=k, ddim_steps=steps, guidance=guidance))
            for k, g in enumerate(goals)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=None)
    parser.add_argument("--goals", type=int, default=200)
    parser.add_argument("--steps", type=int, default=None, help="DDIM steps (default: the model's)")
    parser.add_argument("--guidance", type=float, default=None, help="guidance scale (default: the model's)")
    parser.add_argument("--text", default="a person walks forward")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    planner = Planner(args.model)
    layout, fps = planner.layout, planner.manifest.fps
    rng = np.random.default_rng(args.seed)
    goals = rng.uniform(-SQUARE_HALF_M, SQUARE_HALF_M, size=(args.goals, 2))
    by_mode = {}
    for mode, sampler in MODES.items():
        planner.sampler = sampler
        plans = plan_goals(planner, goals, args.text, args.steps, args.guidance)
        by_mode[mode] = {
            **summary([kinematic_stats(p.states, layout, fps) for p in plans]),
            "largest_root_step_m": round(max(largest_root_step_m(p.states) for p in plans), 4),
            "waypoint_error_m_max": round(max(max(p.waypoint_errors_m) for p in plans), 6),
            "velocity_path_goal_error_m": percentiles(
                [float(np.linalg.norm(velocity_path_xy(p.states, layout, fps)[-1] - g)) for p, g in zip(plans, goals)]),
        }
    clips = deepmimic_clips()
    all_stats = [kinematic_stats(c.states, layout, fps) for c in clips.values()]
    walk_stats = [kinematic_stats(clips[n].states, layout, fps) for n in WALK_CLIPS]
    ours, walks = by_mode["plans"], summary(walk_stats)
    print(
        json.dumps(
            {
                "benchmark": "planner_quality",
                "goals": args.goals,
                "goal_distance_m": percentiles([float(np.linalg.norm(g)) for g in goals]),
                "square_m": 2 * SQUARE_HALF_M,
                "text": args.text,
                "ddim_steps": plans[0].ddim_steps,
                "guidance": plans[0].guidance,
                **by_mode,
                "real_walk_clips": walks,
                "real_all_clips": summary(all_stats),
                "ratio_to_walk_clips": {
                    k: (round(ours[k] / walks[k], 3) if walks[k] > 0 else None) for k in ("foot_skate_m_s", "penetration_mean_m")
                },
                "model_corpus_hash": planner.manifest.corpus_hash,
            }
        )
    )


if __name__ == "__main__":
    main()
