"""`insactor eval instructions`: the analogue of the paper's Tables 1/2 (and Table 4) on the held-out
captions, scored on the executed, simulated motion.

Every held-out paraphrase is run once per seed, from the standing pose, for one plan's length
(196 ticks), no waypoint. Rows:
- real clips: a recorded window of the caption's clip (the ceiling of the evaluator);
- full system: the diffusion planner + the full skill model, in physics;
- no-latent (DReCon-like): the same plans tracked by the no-latent skill model;
- high-level only: the plan itself, played kinematically (no physics, no skill controller);
- low-level only: no planner: the skill controller tracks the clip of the training caption nearest
  to the instruction (text retrieval), in physics.
With perturbation the physical rows are run again with the paper's 2 kg box every second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insactor.evaluation.captions import Caption, heldout_round_robin
from insactor.evaluation.episodes import EpisodeResult, EpisodeSpec
from insactor.evaluation.intervals import interval95
from insactor.planners.evaluator import CANDIDATES


@dataclass(frozen=True)
class InstructionRow:
    """A physical row of the table: which skill model and which planner."""

    name: str
    skills: str
    planner: str


PHYSICAL_ROWS = (
    InstructionRow("full system", "full", "diffusion"),
    InstructionRow("no-latent (DReCon-like)", "no-latent", "diffusion"),
    InstructionRow("low-level only", "full", "retrieval"),
)
REAL_ROW, PLAN_ROW = "real clips", "high-level only"

PAPER_TABLE2 = {
    "full system": {"r_precision_top1": 0.331, "r_precision_top2": 0.497, "r_precision_top3": 0.598, "multimodal_distance": 1.971, "fid": 0.566, "diversity": 4.165},
    "no-latent (DReCon-like)": {"r_precision_top1": 0.265, "r_precision_top2": 0.391, "r_precision_top3": 0.470, "multimodal_distance": 2.570, "fid": 1.244, "diversity": 4.070},
    "full system, perturbed": {"r_precision_top1": 0.312, "r_precision_top2": 0.455, "r_precision_top3": 0.546, "multimodal_distance": 2.203, "fid": 0.694, "diversity": 4.212},
    "no-latent (DReCon-like), perturbed": {"r_precision_top1": 0.233, "r_precision_top2": 0.352, "r_precision_top3": 0.424, "multimodal_distance": 2.850, "fid": 1.829, "diversity": 4.008},
}
"""The paper's Table 2 (HumanML3D test set); real-motion R@3 there is 0.797 (REFERENCES.md)."""

PAPER_TABLE4 = {
    "low-level only": {"r_precision_top1": 0.264, "r_precision_top2": 0.398, "r_precision_top3": 0.460, "multimodal_distance": 2.692, "fid": 1.501, "diversity": 4.370},
    "high-level only": {"r_precision_top1": 0.068, "r_precision_top2": 0.145, "r_precision_top3": 0.188, "multimodal_distance": 3.707, "fid": 1.106, "diversity": 4.148},
}
"""The paper's Table 4 (KIT-ML); its "high only" executes skills output by the diffusion model, ours plays the plan kinematically."""


@dataclass(frozen=True)
class InstructionsConfig:
    """Which captions (the first `texts` of the round robin; None: all), seeds, and whether to add perturbed rows."""

    texts: int | None = None
    seeds: int = 1
    seed: int = 0
    perturb: bool = False
    ticks: int = 196


def captions_of(config: InstructionsConfig) -> list[Caption]:
    """The captions the evaluation instructs with."""
    captions = heldout_round_robin()
    return captions[: config.texts] if config.texts else captions


def row_name(row: InstructionRow, perturb: bool) -> str:
    """The row's name, with ", perturbed" when boxes are thrown."""
    return row.name + (", perturbed" if perturb else "")


def instruction_specs(config: InstructionsConfig) -> list[EpisodeSpec]:
    """The physical episodes: seeds x rows (x clean/perturbed) x captions."""
    specs = []
    for k in range(config.seeds):
        for perturb in (False, True) if config.perturb else (False,):
            for row in PHYSICAL_ROWS:
                for e, caption in enumerate(captions_of(config)):
                    specs.append(EpisodeSpec(
                        variant=row_name(row, perturb), index=e, seed=config.seed + 1000 * k + e, repeat=k, text=caption.text,
                        clip=caption.clip, ticks=config.ticks, skills=row.skills, planner=row.planner, perturb=perturb,
                    ))
    return specs


def kinematic_plans(config: InstructionsConfig, planner) -> list[list[np.ndarray]]:
    """Per seed, the plan of every caption (no waypoint, no history), as planned: the high-level-only row."""
    from insactor.planners.sampler import PlanRequest

    return [[planner.plan(PlanRequest(c.text, seed=config.seed + 1000 * k + e)).states for e, c in enumerate(captions_of(config))]
            for k in range(config.seeds)]


def _top3(ranks: np.ndarray) -> float:
    return round(float(np.mean(ranks < 3)), 3)


def _family(clip: str, episodes: list[EpisodeResult], ranks: np.ndarray) -> dict:
    """One physical row's figures on the episodes of one clip's captions (every seed): falls, executed
    R@3, and the tracking errors of the ticks that tracked a plan (mean per episode, then over them)."""
    mine = [k for k, r in enumerate(episodes) if r.spec.clip == clip]
    return {
        "episodes": len(mine),
        "fall_rate": round(float(np.mean([episodes[k].fell for k in mine])), 3),
        "r_precision_top3": _top3(ranks[mine]),
        "mpjpe_mm": _tracked_mean([1e3 * episodes[k].mpjpe_m for k in mine], 1),
        "root_error_m": _tracked_mean([episodes[k].root_error_m for k in mine], 3),
    }


def _tracked_mean(per_episode: list[np.ndarray], digits: int) -> float | None:
    """Mean over episodes of each one's mean over the ticks it tracked a plan (NaN ticks did not); None if none did."""
    means = [float(np.nanmean(e)) for e in per_episode if np.isfinite(e).any()]
    return round(float(np.mean(means)), digits) if means else None


def _row(name: str, per_seed: list[dict], extra: dict) -> dict:
    return {"name": name, **{key: interval95([s[key] for s in per_seed]).as_json() for key in per_seed[0]}, "per_seed": per_seed, **extra}


def summarize_instructions(config: InstructionsConfig, results: list[EpisodeResult], plans: list[list[np.ndarray]], scorer) -> dict:
    """The JSON of the evaluation: one object per row (figures as {mean, ci95, seeds}), the figures per
    motion family (the clip a caption describes: the real clips' R@3 and, per physical row, falls, R@3
    and tracking errors over every seed), and every physical episode."""
    captions = captions_of(config)
    texts, clips = [c.text for c in captions], [c.clip for c in captions]
    real, real_ranks = scorer.score_real(texts, clips)
    rows = [_row(REAL_ROW, [real], {"kind": "recorded"})]
    families = {c: {REAL_ROW: {"captions": clips.count(c), "r_precision_top3": _top3(real_ranks[np.array(clips) == c])}}
                for c in sorted(set(clips))}
    rows.append(_row(PLAN_ROW, [scorer.score(p, texts, clips) for p in plans], {"kind": "kinematic", "paper": PAPER_TABLE4[PLAN_ROW]}))
    for perturb in (False, True) if config.perturb else (False,):
        for row in PHYSICAL_ROWS:
            name = row_name(row, perturb)
            per_seed, episodes, ranks = [], [], []
            for k in range(config.seeds):
                mine = [r for r in results if r.spec.variant == name and r.spec.repeat == k]
                figures, seed_ranks = scorer.score_with_ranks([r.states for r in mine], texts, clips)
                figures["fall_rate"] = float(np.mean([r.fell for r in mine]))
                per_seed.append(figures)
                episodes += mine
                ranks += list(seed_ranks)
            for clip in families:
                families[clip][name] = _family(clip, episodes, np.array(ranks))
            paper = PAPER_TABLE2.get(name) or PAPER_TABLE4.get(name)
            rows.append(_row(name, per_seed, {"kind": "physics", "skills": row.skills, "planner": row.planner, "perturb": perturb, "paper": paper}))
    return {
        "protocol": "instructions", "texts": len(captions), "seeds": config.seeds, "seed": config.seed, "perturb": config.perturb,
        "ticks": config.ticks, "candidates": CANDIDATES, "rows": rows, "families": families,
        "per_episode": [{"variant": r.spec.variant, "text": r.spec.text, "clip": r.spec.clip, "seed": r.spec.seed, "fell": r.fell,
                         "fell_at_s": r.fell_at_s, "wall_s": round(r.wall_s, 3)} for r in results],
    }


def run_instructions(config: InstructionsConfig, workers: int, scorer) -> tuple[dict, list[EpisodeResult]]:
    """Run every physical episode (in parallel) and the kinematic plans, and summarise."""
    from insactor.evaluation.parallel import run_episodes
    from insactor.planners.sampler import Planner

    results = run_episodes(instruction_specs(config), workers, label="instructions")
    return summarize_instructions(config, results, kinematic_plans(config, Planner()), scorer), results
