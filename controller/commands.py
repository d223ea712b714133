"""Command-line parts of the skill controller: `insactor train skills` and `insactor eval tracking`."""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import resources
from pathlib import Path

from insactor.argtypes import nonnegative_float, nonnegative_int, output_dir, positive_int, seed
from insactor.errors import UserError

VARIANTS = ("full", "no-latent")


def committed_skill_folder(name: str, robot=None) -> Path:
    """A committed skill model folder, models/skills/[<robot's skill_models>/]<name>: a variant's
    default (full, no-latent), or full-2h; the humanoid's when no robot is given. A robot whose
    folder holds no such model is a UserError that says to pass a model folder."""
    folder = Path(str(resources.files("insactor.models") / "skills")) / (robot.skill_models if robot is not None else "") / name
    if robot is not None and not (folder / "manifest.json").is_file():
        raise UserError(f"{robot.path}: {robot.name} has no committed {name} skill model ({folder}): "
                        f"pass a skill model folder trained for it (--skills DIR)")
    return folder


def add_train_skills(train_sub: argparse._SubParsersAction) -> None:
    """Add `insactor train skills`."""
    from insactor.controller.training.config import OBSERVATIONS, SkillTrainConfig

    d = SkillTrainConfig()
    p = train_sub.add_parser("skills", help="train the skill CVAE through a learned world model of MuJoCo (torch)")
    p.add_argument("--variant", choices=VARIANTS, default="full", help="full: latent skills; no-latent: DReCon-like")
    p.add_argument("--kl-weight", type=nonnegative_float, default=d.kl_weight, help="lambda, the KL weight (default: %(default)s)")
    p.add_argument("--rounds", type=positive_int, default=d.rounds, help="collect/fit/train rounds (default: %(default)s)")
    p.add_argument("--worlds", type=positive_int, default=d.worlds, help="MuJoCo worlds stepped in lockstep (shared among the torchrun processes)")
    p.add_argument("--ticks-per-round", type=positive_int, default=d.ticks_per_round, help="ticks per world per round")
    p.add_argument("--wm-steps", type=nonnegative_int, default=d.wm_steps, help="world-model updates per round")
    p.add_argument("--policy-steps", type=nonnegative_int, default=d.policy_steps, help="skill updates per round")
    p.add_argument("--clips", nargs="+", default=list(d.clips), help="reference clips (default: the upright ones)")
    p.add_argument("--plans", type=nonnegative_int, default=d.plans,
                   help="also train on this many diffused plans of the clips' training captions, from the standing pose, "
                        "every other one to a waypoint (default: %(default)s)")
    p.add_argument("--plan-root", choices=("velocity", "feet"), default=d.plan_root,
                   help="the plans' root path: from the standing feet (the planner's default) or from the root's "
                        "own velocity (default: %(default)s)")
    p.add_argument("--errands", type=nonnegative_int, default=d.errands,
                   help="also train on this many errands of the planner's corpus: walks of the walker clips that start "
                        "and stop standing (default: %(default)s)")
    p.add_argument("--standing-start-share", type=float, default=d.standing_start_share,
                   help="the share of collection episodes on plans and errands that start on their first frame, "
                        "standing, as the node's first plan does (default: %(default)s)")
    p.add_argument("--warm-start-steps", type=nonnegative_int, default=d.warm_start_steps,
                   help="round-0 updates that fit the CVAE to open-loop PD tracking before training through the world model")
    p.add_argument("--no-rate-limit", dest="rate_limit", action="store_false",
                   help="train without the robot config's limit on target change per tick (max_velocity_rad_s); "
                        "the safety layer then clips such a model's targets on hardware")
    p.add_argument("--observe", choices=OBSERVATIONS, default=d.observe,
                   help="what the policy is given in collection and training: the simulator's true state, or the state "
                        "estimator on what the robot config's servos and IMU read, as on hardware (default: %(default)s)")
    p.add_argument("--threads", type=positive_int, default=d.threads,
                   help="torch threads of each process for the world-model and skill updates (default: %(default)s)")
    p.add_argument("--collect-workers", type=positive_int,
                   help="worker processes that step each process's share of the worlds; only speed, the transitions "
                        "are the same for any number (default: the CPUs this process may use, divided by the "
                        "torchrun processes on this machine)")
    p.add_argument("--robot", type=Path, help="robot config TOML (default: the built-in humanoid)")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--out", type=output_dir, required=True, help="run folder: checkpoints, replay buffer, log")
    p.add_argument("--resume", action="store_true", help="continue from the run folder's checkpoint")
    p.add_argument("--export", type=output_dir, help="write skill.onnx + manifest.json here when training ends")
    p.set_defaults(func=run_train_skills)


def run_train_skills(args: argparse.Namespace) -> int:
    try:
        from insactor.controller.training.export import export
        from insactor.controller.training.config import SkillTrainConfig
        from insactor.controller.training.train_skills import default_collect_workers, train
    except ImportError as exc:
        raise UserError(f"training needs torch: pip install 'insactor[train]' ({exc})") from None
    if args.kl_weight < 0:
        raise UserError(f"--kl-weight must be >= 0, got {args.kl_weight}")
    if args.warm_start_steps < 0:
        raise UserError(f"--warm-start-steps must be >= 0, got {args.warm_start_steps}")
    if not 0.0 <= args.standing_start_share <= 1.0:
        raise UserError(f"--standing-start-share must be in [0, 1], got {args.standing_start_share}")
    for name in ("plans", "errands"):
        if getattr(args, name) < 0:
            raise UserError(f"--{name} must be >= 0, got {getattr(args, name)}")
    config = SkillTrainConfig(
        clips=tuple(args.clips), plans=args.plans, plan_root=args.plan_root, errands=args.errands,
        standing_start_share=args.standing_start_share, variant=args.variant, kl_weight=args.kl_weight if args.variant == "full" else 0.0,
        rounds=args.rounds, worlds=args.worlds, ticks_per_round=args.ticks_per_round, wm_steps=args.wm_steps,
        policy_steps=args.policy_steps, warm_start_steps=args.warm_start_steps, seed=args.seed,
        rate_limit=args.rate_limit, observe=args.observe, threads=args.threads, collect_workers=args.collect_workers or default_collect_workers(),
    )
    from insactor.robot import load_robot

    robot = load_robot(args.robot)
    trainer = train(config, args.out, resume=args.resume, log=lambda m: print(m, flush=True), robot=robot)
    if args.export and trainer.dist.writes:
        export(trainer, args.export, command=getattr(args, "command_line", None))
        print(f"skill model written to {args.export}", flush=True)
    return 0


def add_eval_tracking(eval_sub: argparse._SubParsersAction) -> None:
    """Add `insactor eval tracking`."""
    p = eval_sub.add_parser("tracking", help="run the skill controller in MuJoCo on reference windows and score it")
    p.add_argument("--source", choices=("clips", "plans"), default="clips")
    p.add_argument("--episodes", type=positive_int, default=26)
    p.add_argument("--perturb", action="store_true", help="throw the paper's 2 kg box every second (scaled to another robot's size and mass)")
    p.add_argument("--variant", choices=VARIANTS, default="full")
    p.add_argument("--model", type=Path, help="skill model folder (default: the committed one of --variant)")
    p.add_argument("--robot", type=Path)
    p.add_argument("--planner", type=Path, help="planner manifest for --source plans (default: the committed one)")
    p.add_argument("--clips", nargs="+", help="reference clips (default: the model's training clips)")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--episode-ticks", type=positive_int, help="ticks per episode (default: a 6.5 s plan at the robot's control rate)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_eval_tracking)


def run_eval_tracking(args: argparse.Namespace) -> int:
    from insactor.controller.eval_tracking import evaluate, make_world, summarize
    from insactor.controller.reference import reference_from_clip
    from insactor.controller.skill_model import SkillModel
    from insactor.datasets.deepmimic import import_clip
    from insactor.robot import load_robot

    robot = load_robot(args.robot)
    folder = args.model or committed_skill_folder(args.variant, robot)
    model = SkillModel(folder, robot)
    world = make_world(robot, args.perturb, args.seed)
    clips = args.clips or list(model.manifest.clips)
    if args.source == "plans":
        from insactor.controller.plan_references import evaluation_plans

        refs = evaluation_plans(robot, world.model, clips, args.episodes, args.seed, args.planner)
    else:
        refs = [reference_from_clip(import_clip(c, robot), robot, model=world.model) for c in clips]
    started = time.perf_counter()
    results = evaluate(world, model, refs, args.episodes, args.seed, args.episode_ticks)
    summary = summarize(results, variant=model.manifest.variant, source=args.source, perturb=args.perturb,
                        seed=args.seed, model=str(folder), wall_seconds=time.perf_counter() - started)
    print(f"{summary['episodes']} episodes: success {summary['success_rate']:.2f}, falls {summary['fall_rate']:.2f}, "
          f"MPJPE {summary['mpjpe_mm']:.1f} mm, root error {summary['root_error_m']:.2f} m, "
          f"heading error {summary['heading_error_deg']:.1f} deg", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(summary))
    return 0
