"""Command-line front ends: `insactor eval waypoint`, `insactor eval instructions`, `insactor bench`,
`insactor report DIR`. With --json the last line of stdout is one JSON object."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from insactor.argtypes import cpu, output_dir, positive_float, positive_int, seed
from insactor.errors import UserError
from insactor.evaluation.parallel import default_workers
from insactor.evaluation.waypoint_rows import ROW_KEYS


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=seed, default=0, help="first seed; seed k of --seeds is SEED + 1000 k (default: %(default)s)")
    p.add_argument("--workers", type=positive_int, default=default_workers(),
                   help="worker processes running episodes (default: the cores this process may use, %(default)s)")
    p.add_argument("--evaluator-steps", type=positive_int, default=1000,
                   help="training steps of the retrieval evaluator that scores fidelity (default: %(default)s)")


def _scorer(args: argparse.Namespace, ticks: int):
    try:
        from insactor.evaluation.fidelity import FidelityScorer
        from insactor.planners.evaluator import EvaluatorConfig
    except ImportError:
        raise UserError("fidelity figures need torch: pip install 'insactor[train]' (or pass --no-fidelity)") from None
    print(f"training the retrieval evaluator ({args.evaluator_steps} steps)...", file=sys.stderr, flush=True)
    return FidelityScorer.train(ticks, EvaluatorConfig(steps=args.evaluator_steps), seed=args.seed)


def _emit(summary: dict, text: str, as_json: bool) -> None:
    print(text, file=sys.stderr if as_json else sys.stdout, flush=True)
    if as_json:
        print(json.dumps(summary), flush=True)


def add_eval_waypoint(eval_sub: argparse._SubParsersAction) -> None:
    """Add `insactor eval waypoint`."""
    p = eval_sub.add_parser("waypoint", help="the paper's waypoint heading test (Table 3) through the whole node in physics")
    p.add_argument("--episodes", type=positive_int, default=30, help="episodes per row and seed (default: %(default)s)")
    p.add_argument("--seeds", type=positive_int, default=3, help="repeats with new goals and captions, for 95%% intervals (default: %(default)s)")
    p.add_argument("--perturb", action="store_true", help="throw the paper's 2 kg box every second (scaled to another robot's size and mass)")
    p.add_argument("--no-fidelity", action="store_true", help="success and falls only: no evaluator (no torch needed)")
    p.add_argument("--goal-replan-s", type=positive_float, help="replan toward the goal this often (default: the node's)")
    arrive = p.add_mutually_exclusive_group()
    arrive.add_argument("--arrive-m", type=positive_float, help="stop and stand this close to the goal (default: the node's)")
    arrive.add_argument("--no-arrive", action="store_true", help="never stop: keep planning toward the goal")
    p.add_argument("--skills", type=Path, help="full skill model folder for the latent rows (default: the committed one)")
    p.add_argument("--no-latent-skills", type=Path,
                   help="no-latent skill model folder for the DReCon-like row (default: the committed one)")
    p.add_argument("--rows", nargs="+", choices=ROW_KEYS, default=list(ROW_KEYS), metavar="ROW",
                   help=f"the rows to run, of {', '.join(ROW_KEYS)} (default: all)")
    p.add_argument("--robot", type=Path, help="robot config (default: the humanoid); the goal square and the success radius "
                                              "scale to its size; another robot than the planner's character needs --no-fidelity")
    p.add_argument("--clips", nargs="+", metavar="CLIP",
                   help="instruct with the held-out captions of these clips only, e.g. the families a robot's skills "
                        "were trained on (default: every clip's)")
    p.add_argument("--absolute-falls", action="store_true",
                   help="count every fallen-looking pose as a fall, also one the plan calls for (a crawl)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON on the last line")
    _add_common(p)
    p.set_defaults(func=run_eval_waypoint)


def caption_clips(names: list[str]) -> tuple[str, ...]:
    """`--clips` checked against the clips that have held-out captions (sorted, each once)."""
    from insactor.planners.corpus import heldout_captions

    known = heldout_captions()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UserError(f"--clips: no held-out captions for {', '.join(unknown)}; the clips are {', '.join(sorted(known))}")
    return tuple(sorted(set(names)))


def waypoint_config(args: argparse.Namespace):
    """The WaypointConfig of `insactor eval waypoint`'s arguments (the node's settings where not given)."""
    from insactor.evaluation.waypoint import WaypointConfig

    node_settings = {} if args.goal_replan_s is None else {"goal_replan_s": args.goal_replan_s}
    if args.no_arrive or args.arrive_m is not None:
        node_settings["arrive_m"] = None if args.no_arrive else args.arrive_m
    if args.absolute_falls:
        node_settings["planned_posture_window_s"] = None
    if args.skills is not None:
        node_settings["full_skills_folder"] = str(args.skills)
    if args.no_latent_skills is not None:
        node_settings["no_latent_skills_folder"] = str(args.no_latent_skills)
    if args.robot is not None:
        node_settings["robot_path"] = str(args.robot)
    if args.clips is not None:
        node_settings["clips"] = caption_clips(args.clips)
    return WaypointConfig(episodes=args.episodes, seeds=args.seeds, seed=args.seed, perturb=args.perturb,
                          rows=tuple(k for k in ROW_KEYS if k in args.rows), **node_settings)


def run_eval_waypoint(args: argparse.Namespace) -> int:
    """Run the waypoint evaluation and print its table (and JSON)."""
    from insactor.evaluation.tables import waypoint_table
    from insactor.evaluation.waypoint import run_waypoint

    from insactor.controller.commands import committed_skill_folder
    from insactor.controller.skill_model import SkillModel

    config = waypoint_config(args)
    robot = config.robot
    if robot.retarget is not None and not args.no_fidelity:
        raise UserError(f"--robot {args.robot}: the fidelity figures score motions of the planner's character, not of "
                        f"{robot.name}: pass --no-fidelity")
    for folder, variant in ((config.full_skills_folder, "full"), (config.no_latent_skills_folder, "no-latent")):
        if any(v.skills == variant for v in config.variants):
            SkillModel(Path(folder) if folder is not None else committed_skill_folder(variant, robot), robot)
    scorer = None if args.no_fidelity else _scorer(args, config.ticks)
    summary, _ = run_waypoint(config, args.workers, scorer)
    _emit(summary, waypoint_table(summary), args.json)
    return 0


def add_eval_instructions(eval_sub: argparse._SubParsersAction) -> None:
    """Add `insactor eval instructions`."""
    p = eval_sub.add_parser("instructions", help="instruction fidelity of the executed motion on held-out captions (Tables 1/2/4)")
    p.add_argument("--texts", type=positive_int, help="the first N held-out captions, round robin over clips (default: all)")
    p.add_argument("--seeds", type=positive_int, default=1, help="repeats with new planner and box seeds (default: %(default)s)")
    p.add_argument("--perturb", action="store_true", help="add the physical rows again with the paper's 2 kg box every second (scaled to the robot)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON on the last line")
    _add_common(p)
    p.set_defaults(func=run_eval_instructions)


def run_eval_instructions(args: argparse.Namespace) -> int:
    """Run the instruction evaluation and print its table (and JSON)."""
    from insactor.evaluation.instructions import InstructionsConfig, run_instructions
    from insactor.evaluation.tables import instructions_table

    if args.texts is not None and args.texts < 2:
        raise UserError(f"--texts must be at least 2 (R-precision needs captions of another clip), got {args.texts}")
    config = InstructionsConfig(texts=args.texts, seeds=args.seeds, seed=args.seed, perturb=args.perturb)
    summary, _ = run_instructions(config, args.workers, _scorer(args, config.ticks))
    _emit(summary, instructions_table(summary), args.json)
    return 0


def _add_bench_sizes(p: argparse.ArgumentParser) -> None:
    from insactor.evaluation.bench import BenchConfig

    d = BenchConfig()
    p.add_argument("--plans", type=positive_int, default=d.plans, help="timed plans (default: %(default)s)")
    p.add_argument("--ddim-steps", type=positive_int, nargs="+", default=list(d.ddim_steps),
                   help="DDIM step counts the planners are also timed at, beside the default model's own (default: %(default)s)")
    p.add_argument("--skill-calls", type=positive_int, default=d.skill_calls, help="timed skill calls (default: %(default)s)")
    p.add_argument("--headless-s", type=positive_float, default=d.headless_s, help="simulated seconds of the headless node run (default: %(default)s)")
    p.add_argument("--paced-s", type=positive_float, default=d.paced_s, help="seconds of the paced node run (default: %(default)s)")
    p.add_argument("--hal-cycles", type=positive_int, default=d.hal_cycles, help="HAL cycles per bus (default: %(default)s)")
    p.add_argument("--cpu", type=cpu, help="pin the paced run to this CPU")


def _bench_config(args: argparse.Namespace):
    from insactor.evaluation.bench import BenchConfig

    return BenchConfig(plans=args.plans, ddim_steps=tuple(args.ddim_steps), skill_calls=args.skill_calls, headless_s=args.headless_s, paced_s=args.paced_s,
                       hal_cycles=args.hal_cycles, cpu=args.cpu)


def add_bench(sub: argparse._SubParsersAction) -> None:
    """Add `insactor bench`."""
    p = sub.add_parser("bench", help="run-time figures: planner and skill latency, loop lateness, node speed, HAL cycle")
    _add_bench_sizes(p)
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object on the last line")
    p.set_defaults(func=run_bench_command)


def run_bench_command(args: argparse.Namespace) -> int:
    """Run the benchmark and print its headline lines (and JSON)."""
    from insactor.evaluation.bench import bench_lines, run_bench

    result = run_bench(_bench_config(args))
    _emit(result, "\n".join(bench_lines(result)), args.json)
    return 0


def add_report(sub: argparse._SubParsersAction) -> None:
    """Add `insactor report DIR`."""
    p = sub.add_parser("report", help="run the evaluations and the benchmark, write DIR/report.md with tables and PNG plots")
    p.add_argument("dir", type=output_dir, help="output folder (created if missing)")
    p.add_argument("--episodes", type=positive_int, default=30, help="waypoint episodes per row and seed (default: %(default)s)")
    p.add_argument("--seeds", type=positive_int, default=3, help="waypoint seeds (default: %(default)s)")
    p.add_argument("--texts", type=positive_int, help="held-out captions of the instruction evaluation (default: all)")
    p.add_argument("--instruction-seeds", type=positive_int, default=1, help="instruction evaluation seeds (default: %(default)s)")
    _add_bench_sizes(p)
    _add_common(p)
    p.set_defaults(func=run_report)


def run_report(args: argparse.Namespace) -> int:
    """Write the report and say where it is."""
    from insactor.evaluation.instructions import InstructionsConfig
    from insactor.evaluation.report import ReportConfig, write_report
    from insactor.evaluation.waypoint import WaypointConfig

    config = ReportConfig(
        waypoint=WaypointConfig(episodes=args.episodes, seeds=args.seeds, seed=args.seed),
        instructions=InstructionsConfig(texts=args.texts, seeds=args.instruction_seeds, seed=args.seed, perturb=True),
        bench=_bench_config(args), workers=args.workers, evaluator_steps=args.evaluator_steps,
    )
    path = write_report(args.dir, config, getattr(args, "command_line", "insactor report"), log=lambda m: print(m, file=sys.stderr, flush=True))
    print(f"report written to {path}")
    return 0


def register(sub: argparse._SubParsersAction, eval_sub: argparse._SubParsersAction) -> None:
    """Add `eval waypoint`, `eval instructions`, `bench` and `report`."""
    add_eval_waypoint(eval_sub)
    add_eval_instructions(eval_sub)
    add_bench(sub)
    add_report(sub)
