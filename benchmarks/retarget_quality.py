"""Retargeting quality and time (planners/retarget.py): the 20 DeepMimic clips and waypoint plans
retargeted onto a robot (default: the OP3).

For the character's motion and the robot's, side by side: foot skating (mean speed of a foot's
lowest corner while in contact, m/s) and floor penetration (mean and max depth of the lowest foot
corner below the floor, m), also divided by the scale (the robot's figures in the character's
units: equal numbers mean the robot skates as much for its size); the share of frame pairs with a
foot in contact. For the robot alone: the smallest distance of a hinge to a limit, how often IK
left a hinge on a limit (of all hinge-frames, and of frames with any), the key points' residuals
after IK (position in mm and orientation in deg, p50/p95/max per key point), and the time per plan
(wall clock, p50/p99; with `--goals`, the 196-frame waypoint plans, each retargeted right after
it is planned so the two are timed under the same load, with the retargeting's CPU time and its
median ratio to the planner's time). Waypoint goals are drawn
uniformly in a 6 x 6 m square around the start, seed k for goal k, as in planner_quality.py.
Prints one JSON object.
Usage: python benchmarks/retarget_quality.py [--robot configs/robots/op3.toml] [--goals 200] [--model models/planner]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from insactor.percentiles import percentile_summary
from insactor.planners.corpus import deepmimic_clips
from insactor.planners.kinematics import KinematicStats, kinematic_stats
from insactor.planners.retarget import RetargetedPlan, Retargeter
from insactor.robot import builtin_robot_path, load_robot

SQUARE_HALF_M = 3.0


def motion_summary(stats: list[KinematicStats], scale: float = 1.0) -> dict:
    """Mean skating, contact share and penetration over sequences, and the largest penetration;
    with `scale`, skating and penetration also in the character's units (divided by it)."""
    out = {
        "foot_skate_m_s": round(float(np.mean([s.foot_skate_m_s for s in stats])), 4),
        "contact_fraction": round(float(np.mean([s.contact_fraction for s in stats])), 3),
        "penetration_mean_m": round(float(np.mean([s.penetration_mean_m for s in stats])), 5),
        "penetration_max_m": round(max(s.penetration_max_m for s in stats), 4),
    }
    if scale != 1.0:
        out.update({f"{k}_over_scale": round(out[k] / scale, 4) for k in ("foot_skate_m_s", "penetration_mean_m", "penetration_max_m")})
    return out


def robot_summary(retargeter: Retargeter, plans: list[RetargetedPlan]) -> dict:
    """Joint-limit margin and hits, key-point residuals and time over retargeted plans."""
    margin = np.concatenate([p.limit_margin_rad for p in plans])
    at_limit = np.concatenate([p.at_limit for p in plans])
    names = retargeter.robot.joint_names
    hits = {names[j]: round(float(at_limit[:, j].mean()), 4) for j in np.argsort(-at_limit.mean(axis=0))[:5] if at_limit[:, j].any()}
    pos = np.concatenate([p.position_error_m for p in plans]) * 1e3
    rot = np.degrees(np.concatenate([p.orientation_error_rad for p in plans]))
    key_points = {}
    for i, kp in enumerate(retargeter.key_points):
        c = kp.config
        name = f"{c.character_body}->{c.robot_body}" + ("" if c.match != "limb" else f" (limb from {c.robot_from})")
        if c.character_offset_m != (0.0, 0.0, 0.0) and c.match == "limb":
            name = f"{c.character_body}+offset->{c.robot_body}+offset (limb from {c.robot_from})"
        row = {}
        if kp.positional:
            row["position_mm"] = percentile_summary(pos[:, i].tolist(), digits=2, percentiles=(50, 95))
        if kp.oriented:
            row["orientation_deg"] = percentile_summary(rot[:, i].tolist(), digits=2, percentiles=(50, 95))
        key_points[name] = row
    return {
        "limit_margin_rad_min": round(float(margin.min()), 4),
        "limit_margin_rad_p1": round(float(np.percentile(margin.min(axis=1), 1)), 4),
        "at_limit_hinge_frames": round(float(at_limit.mean()), 4),
        "at_limit_frames": round(float(at_limit.any(axis=1).mean()), 4),
        "at_limit_most": hits,
        "held_contact_fraction": round(float(np.mean([p.contact.mean() for p in plans])), 3),
        "key_points": key_points,
        "retarget_ms": percentile_summary([p.latency_ms for p in plans], digits=1, percentiles=(50, 99)),
        "frames": percentile_summary([float(len(p.states)) for p in plans], digits=0, percentiles=(50,)),
    }


def compare(retargeter: Retargeter, sequences: list[np.ndarray], fps: float, plans: list[RetargetedPlan] | None = None) -> dict:
    """The character's sequences and their retargeted copies (`plans`, or retargeted here), measured."""
    plans = plans if plans is not None else [retargeter.retarget(s, fps) for s in sequences]
    character = [kinematic_stats(s, retargeter.character_layout, fps) for s in sequences]
    robot = [kinematic_stats(p.states, retargeter.layout, fps, retargeter.robot_feet) for p in plans]
    return {
        "character": motion_summary(character),
        "robot": {**motion_summary(robot, retargeter.scale), **robot_summary(retargeter, plans)},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robot", type=Path, default=builtin_robot_path("op3"))
    parser.add_argument("--goals", type=int, default=200, help="waypoint plans (0: the clips only)")
    parser.add_argument("--model", type=Path, default=None, help="planner manifest or folder (default: models/planner)")
    parser.add_argument("--text", default="a person walks forward")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    t0 = time.perf_counter()
    retargeter = Retargeter(load_robot(args.robot))
    setup_s = time.perf_counter() - t0
    clips = deepmimic_clips()
    fps = next(iter(clips.values())).fps
    retargeter.retarget(next(iter(clips.values())).states, fps)  # warm-up
    result = {
        "benchmark": "retarget_quality",
        "robot": retargeter.robot.name,
        "character": retargeter.character.name,
        "scale": round(retargeter.scale, 4),
        "ik_iterations": retargeter.config.ik_iterations,
        "setup_s": round(setup_s, 2),
        "clips": {"count": len(clips), **compare(retargeter, [c.states for c in clips.values()], fps)},
        "clips_by_name": {},
    }
    for name, clip in clips.items():
        row = compare(retargeter, [clip.states], fps)
        result["clips_by_name"][name] = {
            "character_skate_m_s": row["character"]["foot_skate_m_s"],
            "robot_skate_over_scale_m_s": row["robot"]["foot_skate_m_s_over_scale"],
            "robot_penetration_max_over_scale_m": row["robot"]["penetration_max_m_over_scale"],
            "at_limit_frames": row["robot"]["at_limit_frames"],
        }
    if args.goals > 0:
        from insactor.planners.sampler import Planner, PlanRequest

        planner = Planner(args.model)
        goals = np.random.default_rng(args.seed).uniform(-SQUARE_HALF_M, SQUARE_HALF_M, size=(args.goals, 2))
        plans, retargeted, cpu_ms = [], [], []
        for k, g in enumerate(goals):  # each plan retargeted at once, so both are timed under the same load
            plans.append(planner.plan(PlanRequest(args.text, waypoints_xy=(tuple(g),), seed=k)))
            cpu = time.process_time()
            retargeted.append(retargeter.retarget(plans[-1].states, planner.manifest.fps))
            cpu_ms.append((time.process_time() - cpu) * 1e3)
        result["waypoint_plans"] = {"count": len(plans), "text": args.text,
                                    **compare(retargeter, [p.states for p in plans], planner.manifest.fps, retargeted)}
        result["waypoint_plans"]["robot"]["retarget_cpu_ms"] = percentile_summary(cpu_ms, digits=1, percentiles=(50, 99))
        result["planner_ms"] = percentile_summary([p.latency_ms for p in plans], digits=1, percentiles=(50, 99))
        result["retarget_over_planner_p50"] = round(float(np.median([r.latency_ms / p.latency_ms for r, p in zip(retargeted, plans)])), 3)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
