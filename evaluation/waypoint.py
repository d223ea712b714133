"""`insactor eval waypoint`: the paper's waypoint heading protocol (Table 3) through the whole node in physics.

Each episode starts standing at the origin facing +x; the goal is drawn uniformly in the 6 x 6 m
square centred on the origin; the node runs one plan's length (6.5 s: 196 ticks on the humanoid)
headless; success is the final pelvis within 0.5 m of the goal. On another robot (`--robot`) the
square and the radius scale by its leg-length ratio (`sim.standing.size_scale`: the OP3's 0.245
makes them 1.47 x 1.47 m and 0.12 m). Rows (as Table 3): language + waypoint, waypoint only
(the planner's unconditional model), language only (no waypoint given; success still scored
against the goal), and the DReCon-like row (the no-latent skill model tracking the same plans);
then a baseline the paper does not have: the same plans tracked open loop by PD alone
(`node.plan_pd.PlanPdBaseline`, no skill model).
Within a seed every row sees the same goals and captions (held-out paraphrases); each seed draws
new ones. Figures are means over seeds with 95% t intervals.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from insactor.evaluation.captions import heldout_round_robin
from insactor.controller.eval_tracking import EPISODE_S
from insactor.evaluation.episodes import EpisodeResult, EpisodeSpec, success_radius_m
from insactor.evaluation.intervals import interval95
from insactor.evaluation.waypoint_rows import PAPER_TABLE3, ROW_KEYS, VARIANTS, WaypointVariant
from insactor.node.config import NodeConfig
from insactor.robot import RobotConfig, load_robot
from insactor.sim.standing import size_scale

SQUARE_HALF_M = 3.0
"""Goals are uniform in [-3, 3] x [-3, 3] m (the character's metres)."""


@dataclass(frozen=True)
class WaypointConfig:
    """How many episodes (per row and seed), seeds, whether boxes are thrown, the robot config
    (None: the humanoid) and the skill models that replace the committed ones."""

    episodes: int = 30
    seeds: int = 3
    seed: int = 0
    perturb: bool = False
    robot_path: str | None = None
    goal_replan_s: float | None = NodeConfig.goal_replan_s
    arrive_m: float | None = NodeConfig.arrive_m
    planned_posture_window_s: float | None = NodeConfig.planned_posture_window_s
    full_skills_folder: str | None = None
    no_latent_skills_folder: str | None = None
    rows: tuple[str, ...] = ROW_KEYS
    """The rows to run (`WaypointVariant.key`), in the table's order."""
    clips: tuple[str, ...] | None = None
    """Instruct with the held-out captions of these clips only (None: of every clip)."""

    @property
    def variants(self) -> tuple[WaypointVariant, ...]:
        """The rows to run."""
        return tuple(v for v in VARIANTS if v.key in self.rows)

    @functools.cached_property
    def robot(self) -> RobotConfig:
        """The robot the episodes run on (loaded once)."""
        return load_robot(self.robot_path)

    @property
    def ticks(self) -> int:
        """One plan's length (EPISODE_S) at the robot's control rate."""
        return self.robot.ticks_in(EPISODE_S)

    @property
    def square_half_m(self) -> float:
        """Half the goal square's side on the robot."""
        return SQUARE_HALF_M * size_scale(self.robot)


def goals(seed: int, count: int, half_m: float = SQUARE_HALF_M) -> np.ndarray:
    """`count` goals (m) uniform in the square of half side `half_m`, for one seed."""
    return np.random.default_rng(seed).uniform(-half_m, half_m, size=(count, 2))


def waypoint_specs(config: WaypointConfig) -> list[EpisodeSpec]:
    """Every episode of the evaluation: seeds x rows x episodes."""
    captions = heldout_round_robin(config.clips)
    specs = []
    for k in range(config.seeds):
        seed = config.seed + 1000 * k
        order = np.random.default_rng(seed).permutation(len(captions))
        targets = goals(seed, config.episodes, config.square_half_m)
        for variant in config.variants:
            for e in range(config.episodes):
                caption = captions[order[e % len(order)]]
                specs.append(EpisodeSpec(
                    variant=variant.name, index=e, seed=seed + e, repeat=k, text=caption.text, clip=caption.clip, ticks=config.ticks,
                    skills=variant.skills, planner=variant.planner, goal_xy=(float(targets[e, 0]), float(targets[e, 1])),
                    use_waypoint=variant.waypoint, perturb=config.perturb, goal_replan_s=config.goal_replan_s,
                    arrive_m=config.arrive_m, planned_posture_window_s=config.planned_posture_window_s,
                    full_skills_folder=config.full_skills_folder, no_latent_skills_folder=config.no_latent_skills_folder,
                    robot_path=config.robot_path,
                ))
    return specs


def _seed_row(results: list[EpisodeResult], scorer) -> dict[str, float]:
    row = {
        "success_rate": float(np.mean([r.success for r in results])),
        "fall_rate": float(np.mean([r.fell for r in results])),
        "upright_success_rate": float(np.mean([r.success and not r.fell for r in results])),
        "reached_rate": float(np.mean([r.goal_reached for r in results])),
        "goal_error_m": float(np.mean([r.goal_error_m for r in results])),
    }
    if scorer is not None:
        row.update(scorer.score([r.states for r in results], [r.spec.text for r in results], [r.spec.clip for r in results]))
    return row


def summarize_waypoint(config: WaypointConfig, results: list[EpisodeResult], scorer) -> dict:
    """The JSON of the evaluation: one object per row with per-seed figures and their means and intervals;
    the top-level success_rate and fall_rate are the first row's means (language+waypoint, unless
    left out). `scorer`: a FidelityScorer, or None to leave out the fidelity figures."""
    rows = []
    for variant in config.variants:
        mine = [r for r in results if r.spec.variant == variant.name]
        per_seed = [_seed_row([r for r in mine if r.spec.repeat == k], scorer) for k in range(config.seeds)]
        rows.append({
            "name": variant.name, "language": variant.language, "waypoint": variant.waypoint, "skills": variant.skills,
            "planner": variant.planner, "episodes": len(mine),
            **{key: interval95([s[key] for s in per_seed]).as_json() for key in per_seed[0]},
            "per_seed": per_seed, "paper": PAPER_TABLE3.get(variant.name),
        })
    head = rows[0]
    return {
        "protocol": "waypoint", "episodes": config.episodes, "seeds": config.seeds, "seed": config.seed, "perturb": config.perturb,
        "ticks": config.ticks, "goal_replan_s": config.goal_replan_s, "arrive_m": config.arrive_m,
        "planned_posture_window_s": config.planned_posture_window_s, "full_skills_folder": config.full_skills_folder,
        "no_latent_skills_folder": config.no_latent_skills_folder, "robot": config.robot.name,
        "success_radius_m": success_radius_m(config.robot), "square_half_m": config.square_half_m,
        "rows": list(config.rows), "clips": None if config.clips is None else list(config.clips),
        "success_rate": head["success_rate"]["mean"], "fall_rate": head["fall_rate"]["mean"], "variants": rows,
        "per_episode": [episode_json(r) for r in results],
    }


def episode_json(r: EpisodeResult) -> dict:
    """One episode's scalar figures."""
    s = r.spec
    return {
        "variant": s.variant, "index": s.index, "seed": s.seed, "repeat": s.repeat, "text": s.text, "clip": s.clip, "perturb": s.perturb,
        "goal_xy": None if s.goal_xy is None else [round(v, 4) for v in s.goal_xy],
        "final_xy": [round(v, 4) for v in r.final_xy], "goal_error_m": None if r.goal_error_m is None else round(r.goal_error_m, 4),
        "success": r.success, "fell": r.fell, "fell_at_s": r.fell_at_s, "goal_reached": r.goal_reached,
        "plans_installed": r.plans_installed, "wall_s": round(r.wall_s, 3),
    }


def run_waypoint(config: WaypointConfig, workers: int, scorer) -> tuple[dict, list[EpisodeResult]]:
    """Run every episode (in parallel) and summarise; the episodes come back too (for the report's plots)."""
    from insactor.evaluation.parallel import run_episodes

    results = run_episodes(waypoint_specs(config), workers, label="waypoint")
    return summarize_waypoint(config, results, scorer), results
