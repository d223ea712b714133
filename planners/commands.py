"""Command-line front ends of the planner: `insactor plan`, `insactor train planner`, `insactor eval
plans` and `insactor quantize planner`.

`register(subparsers)` adds them to the `insactor` parser (`torchrun ... -m insactor.cli train planner`
runs the training on several processes). With --json the last line of stdout is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from insactor.argtypes import finite_float, nonnegative_float, output_dir, output_file, positive_float, positive_int, seed, waypoint
from insactor.errors import UserError
from insactor.robot import RobotConfig


def add_plan(sub: argparse._SubParsersAction) -> None:
    """Add `plan "TEXT" [--waypoint X,Y ...] [--history FILE] [--seed N] [--robot FILE] [--out plan.npz] [--render plan.mp4] [--json]`."""
    p = sub.add_parser("plan", help="plan a motion from an instruction with the diffusion planner")
    p.add_argument("text", help='the instruction, e.g. "a person walks forward"')
    p.add_argument("--waypoint", type=waypoint, action="append", default=[], metavar="X,Y", help="world x,y in m; repeat for several (replanned one after another); write --waypoint=-1,3 when x is negative")
    p.add_argument("--history", type=Path, metavar="FILE", help="executed states to continue from: .npy (frames, dim) or .npz with 'states'")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--steps", type=positive_int, help="DDIM steps (default: the model's)")
    p.add_argument("--guidance", type=nonnegative_float, help="classifier-free guidance scale (default: the model's, its waypoint_guidance with a waypoint)")
    p.add_argument("--model", type=Path, help="planner manifest or its folder (default: models/planner)")
    p.add_argument("--robot", type=Path, metavar="FILE",
                   help="a robot config with a [retarget] table (e.g. configs/robots/op3.toml): the plan is retargeted to it too")
    p.add_argument("--out", type=output_file, metavar="plan.npz",
                   help="write states, fps, history_frames, text (with --robot also robot_states, robot_qpos)")
    p.add_argument("--render", type=output_file, metavar="plan.mp4",
                   help="write a video of the plan played back kinematically (with --robot: the character and the robot side by side)")
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")
    p.set_defaults(func=run_plan)


def render_plan(states: np.ndarray, fps: float, path: Path, robot_states: tuple[RobotConfig, np.ndarray] | None = None) -> None:
    """Play the plan back kinematically on the humanoid (each frame set as the MuJoCo state) into an
    MP4; with `robot_states` (a robot and its retargeted states), the robot plays beside it."""
    import mujoco

    from insactor.robot import load_robot
    from insactor.sim.model import build_model, model_index
    from insactor.sim.render import VideoWriter
    from insactor.sim.state import set_state

    panes = [(load_robot(), states)] + ([robot_states] if robot_states is not None else [])
    worlds = []
    for robot, pane_states in panes:
        model = build_model(robot)
        worlds.append((model, model_index(model, robot), mujoco.MjData(model), pane_states))
    video = VideoWriter([w[0] for w in worlds], path, fps)
    try:
        for frame in range(len(states)):
            for model, index, data, pane_states in worlds:
                set_state(model, data, index, pane_states[frame])
            video.capture(*(w[2] for w in worlds))
    finally:
        video.close()


def _read_history(path: Path) -> np.ndarray:
    if not path.is_file():
        raise UserError(f"--history {path}: no such file")
    try:
        data = np.load(path, allow_pickle=False)
        states = data["states"] if isinstance(data, np.lib.npyio.NpzFile) else data
    except (OSError, ValueError, KeyError):
        raise UserError(f"--history {path}: not a .npy states array or an .npz with 'states'") from None
    return np.asarray(states, dtype=float)


def _retargeter(path: Path, planner_layout):
    """The retargeter of the robot config at `path`; UserError unless it retargets the planner's character."""
    from insactor.planners.retarget import Retargeter
    from insactor.robot import load_robot

    robot = load_robot(path)
    if robot.retarget is None:
        raise UserError(f"--robot {path}: the config has no [retarget] table, so plans cannot be retargeted to it")
    retargeter = Retargeter(robot)
    if retargeter.character_layout != planner_layout:
        raise UserError(f"--robot {path}: it retargets {retargeter.character.name}'s plans, the planner plans for other bodies")
    return retargeter


def robot_summary(retargeter, retargeted) -> dict:
    """The JSON figures of a retargeted plan: where its root ends, the scale, the key points' residual
    (m and rad, largest), the smallest joint-limit margin, how often a hinge sat on a limit, the time."""
    states = retargeted.states
    return {
        "name": retargeter.robot.name,
        "frames": len(states),
        "final_root_xy": [round(float(states[-1, 0]), 4), round(float(states[-1, 1]), 4)],
        "scale": round(retargeter.scale, 4),
        "key_point_error_m_max": round(float(np.nanmax(retargeted.position_error_m)), 4),
        "key_point_error_rad_max": round(float(np.nanmax(retargeted.orientation_error_rad)), 4),
        "limit_margin_rad_min": round(float(retargeted.limit_margin_rad.min()), 4),
        "at_limit_fraction": round(float(retargeted.at_limit.mean()), 4),
        "retarget_ms": round(retargeted.latency_ms, 2),
    }


def run_plan(args: argparse.Namespace) -> int:
    """Plan, retarget with --robot, print a summary (and JSON), write the plan file and the video."""
    from insactor.planners.sampler import Planner, PlanRequest

    planner = Planner(args.model)
    retargeter = _retargeter(args.robot, planner.layout) if args.robot else None
    history = _read_history(args.history) if args.history else None
    plan = planner.plan(
        PlanRequest(args.text, tuple(args.waypoint), history, seed=args.seed, ddim_steps=args.steps, guidance=args.guidance)
    )
    retargeted = retargeter.retarget(plan.states, plan.fps) if retargeter is not None else None
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        robot_arrays = {"robot_states": retargeted.states, "robot_qpos": retargeted.qpos} if retargeted is not None else {}
        np.savez(args.out, states=plan.states, fps=plan.fps, history_frames=plan.history_frames, text=plan.text, **robot_arrays)
    if args.render:
        render_plan(plan.states, plan.fps, args.render, (retargeter.robot, retargeted.states) if retargeted is not None else None)
    m = planner.manifest
    weights = f", {m.quantization.weights} weights" if m.quantization else ""
    model = f"{planner.manifest_path} ({m.corpus_hash[:15]}, {m.training.steps} steps{weights})"
    x, y = plan.final_root_xy
    err = max(plan.waypoint_errors_m) if plan.waypoint_errors_m else None
    if plan.unknown_words:
        print(f"note: words the training captions never use: {', '.join(plan.unknown_words)}", file=sys.stderr)
    if plan.read_as != plan.text:
        print(f"note: planned for \"{plan.read_as}\" (inflections of training words read as those words)", file=sys.stderr)
    print(
        f"{len(plan.states)} frames at {plan.fps:g} Hz ({len(plan.states) / plan.fps:.1f} s), root ends at ({x:.2f}, {y:.2f}) m, "
        f"{plan.ddim_steps} DDIM steps, {plan.latency_ms:.0f} ms" + (f", written to {args.out}" if args.out else "")
        + (f", rendered to {args.render}" if args.render else "")
    )
    robot = robot_summary(retargeter, retargeted) if retargeted is not None else None
    if robot is not None:
        rx, ry = robot["final_root_xy"]
        print(
            f"{robot['name']}: retargeted at scale {robot['scale']:g}, root ends at ({rx:.2f}, {ry:.2f}) m, key points within "
            f"{robot['key_point_error_m_max'] * 1e3:.0f} mm, joints {robot['limit_margin_rad_min']:.2f} rad from their limits at the "
            f"closest, {robot['retarget_ms']:.0f} ms"
        )
    if args.json:
        print(
            json.dumps(
                {
                    "frames": len(plan.states),
                    "fps": plan.fps,
                    "final_root_xy": [round(x, 4), round(y, 4)],
                    "waypoint_error_m": None if err is None else round(err, 4),
                    "waypoint_errors_m": [round(e, 4) for e in plan.waypoint_errors_m],
                    "latency_ms": round(plan.latency_ms, 2),
                    "model": model,
                    "text": plan.text,
                    "read_as": plan.read_as,
                    "unknown_words": list(plan.unknown_words),
                    "history_frames": plan.history_frames,
                    "ddim_steps": plan.ddim_steps,
                    "guidance": plan.guidance,
                    "sampler": asdict(plan.sampler),
                    "seed": args.seed,
                    "robot": robot,
                }
            )
        )
    return 0


def add_train_planner(train_sub: argparse._SubParsersAction) -> None:
    """Add `planner` to the subparsers of `insactor train`."""
    from insactor.planners.config import DenoiserConfig, TrainConfig

    d, m = TrainConfig, DenoiserConfig
    p = train_sub.add_parser("planner", help="train the diffusion planner (torch; runs under torchrun too)")
    p.add_argument("--data", default="deepmimic", help="deepmimic, synthetic, humanml3d:FOLDER or kit:FOLDER (default: %(default)s)")
    p.add_argument("--out", type=output_dir, default=Path("models/planner"), help="folder for planner.onnx + planner.json (default: %(default)s)")
    p.add_argument("--checkpoint-dir", type=output_dir, default=Path("runs/planner"), help="checkpoint folder (default: %(default)s)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --checkpoint-dir")
    p.add_argument("--steps", type=positive_int, default=d.steps)
    p.add_argument("--max-minutes", type=positive_float, help="stop (and export) after this much training wall time")
    p.add_argument("--stop-at-step", type=positive_int, help="stop (checkpoint and export) at this step; --resume goes on")
    p.add_argument("--batch-size", type=positive_int, default=d.batch_size)
    p.add_argument("--lr", type=nonnegative_float, default=d.lr, help="learning rate (0: the weights stay as they start)")
    p.add_argument("--width", type=positive_int, default=m.width)
    p.add_argument("--layers", type=positive_int, default=m.layers)
    p.add_argument("--heads", type=positive_int, default=m.heads)
    p.add_argument("--plan-frames", type=positive_int, default=m.plan_frames)
    p.add_argument("--checkpoint-every", type=positive_int, default=d.checkpoint_every)
    p.add_argument("--velocity-weight", type=finite_float, default=d.velocity_weight,
                   help="weight of the frame-to-frame change error beside the per-frame error (default: %(default)s)")
    p.add_argument("--foot-contact-weight", type=finite_float, default=d.foot_contact_weight,
                   help="weight of the squared error (m/s) of the world velocity of the feet that stand in the "
                        "reference, under the root path the sampler rebuilds from velocity (default: %(default)s)")
    p.add_argument("--skip-connection", action="store_true",
                   help="output sqrt(alpha_bar) x_t plus a scaled correction instead of x0 directly")
    p.add_argument("--init-from", type=Path,
                   help="start from the weights of this checkpoint or exported planner.onnx (a model of the same size)")
    p.add_argument("--distill-from", type=Path,
                   help="a teacher planner (checkpoint or exported planner.onnx, the same size): train a student that samples in "
                        "--student-steps DDIM steps what the teacher does in twice as many (progressive distillation; the "
                        "student starts from the teacher unless --init-from says otherwise)")
    p.add_argument("--student-steps", type=positive_int, default=d.student_ddim_steps,
                   help="the distilled student's DDIM steps, written into its manifest (default: %(default)s)")
    p.add_argument("--distill-guidance", action="store_true",
                   help="the student also learns the teacher's classifier-free guidance (its guidance on plans without a goal, "
                        "its waypoint guidance on plans with one) and is written with guidance 1.0: one network call per step")
    p.add_argument("--threads", type=positive_int, default=1, help="torch threads per process (default: %(default)s)")
    p.add_argument("--seed", type=seed, default=0)
    p.set_defaults(func=run_train_planner)


def run_train_planner(args: argparse.Namespace) -> int:
    """Build the corpus, train, export; prints where the model went."""
    try:
        from insactor.planners.train import TrainConfig, train
    except ImportError:
        raise UserError("training needs torch: pip install 'insactor[train]'") from None
    if args.velocity_weight < 0:
        raise UserError(f"--velocity-weight must be >= 0, got {args.velocity_weight}")
    if args.foot_contact_weight < 0:
        raise UserError(f"--foot-contact-weight must be >= 0, got {args.foot_contact_weight}")
    if args.distill_from is not None and args.student_steps < 2:
        raise UserError(f"--student-steps must be >= 2 to distill, got {args.student_steps}")
    if args.distill_guidance and args.distill_from is None:
        raise UserError("--distill-guidance needs --distill-from: it is a way of distilling a teacher")
    if args.distill_from is not None and args.foot_contact_weight > 0:
        raise UserError("--distill-from and --foot-contact-weight do not go together: a student learns its teacher's plans")
    from insactor.planners.config import DenoiserConfig
    from insactor.planners.corpus import CorpusConfig

    cfg = TrainConfig(
        out_dir=args.out,
        checkpoint_dir=args.checkpoint_dir,
        data=args.data,
        steps=args.steps,
        batch_size=args.batch_size,
        lr=args.lr,
        velocity_weight=args.velocity_weight,
        foot_contact_weight=args.foot_contact_weight,
        warmup_steps=min(500, max(args.steps // 10, 1)),
        checkpoint_every=args.checkpoint_every,
        max_minutes=args.max_minutes,
        stop_at_step=args.stop_at_step,
        seed=args.seed,
        threads=args.threads,
        resume=args.resume,
        init_from=args.init_from or args.distill_from,
        distill_from=args.distill_from,
        student_ddim_steps=args.student_steps,
        distill_guidance=args.distill_guidance,
        model=DenoiserConfig(plan_frames=args.plan_frames, width=args.width, layers=args.layers, heads=args.heads,
                             skip=args.skip_connection),
        corpus=CorpusConfig(plan_frames=args.plan_frames),
    )
    manifest = train(cfg, command=getattr(args, "command_line", None) or shlex.join(["insactor", *sys.argv[1:]]))
    if manifest is not None:
        print(f"planner written to {manifest.parent} ({manifest.name})")
    return 0


def add_eval_plans(eval_sub: argparse._SubParsersAction) -> None:
    """Add `plans` to the subparsers of `insactor eval`."""
    p = eval_sub.add_parser("plans", help="instruction fidelity of the planner on held-out paraphrases (needs torch)")
    p.add_argument("--model", type=Path, help="planner manifest or its folder (default: models/planner)")
    p.add_argument("--steps", type=positive_int, nargs="+", default=[10, 20, 50], help="DDIM step counts (default: 10 20 50)")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--json", action="store_true", help="print the figures as JSON on the last line")
    p.set_defaults(func=run_eval_plans)


def run_eval_plans(args: argparse.Namespace) -> int:
    """Train the retrieval evaluator on the corpus, plan every held-out paraphrase, print the figures."""
    try:
        import torch

        from insactor.planners.evaluator import evaluate_plans
    except ImportError:
        raise UserError("evaluation needs torch: pip install 'insactor[train]'") from None
    from insactor.planners.corpus import CorpusConfig, build_corpus, deepmimic_clips, heldout_captions
    from insactor.planners.sampler import Planner

    torch.set_num_threads(1)
    planner = Planner(args.model)
    corpus = build_corpus(deepmimic_clips(), planner.layout, CorpusConfig(plan_frames=planner.manifest.plan_frames))
    if corpus.hash != planner.manifest.corpus_hash:
        print(f"note: the model was trained on corpus {planner.manifest.corpus_hash[:15]}, evaluating on {corpus.hash[:15]}", file=sys.stderr)
    result = evaluate_plans(planner, corpus, heldout_captions(), tuple(args.steps), seed=args.seed)
    result["corpus_hash"] = corpus.hash
    for name, row in result.items():
        if isinstance(row, dict):
            print(f"{name:8s} " + "  ".join(f"{k} {v}" for k, v in row.items()))
    if args.json:
        print(json.dumps(result))
    return 0


def add_quantize_planner(quantize_sub: argparse._SubParsersAction) -> None:
    """Add `planner` to the subparsers of `insactor quantize`."""
    p = quantize_sub.add_parser("planner", help="write an int8 copy of a trained planner (needs the onnx package)")
    p.add_argument("--model", type=Path, default=Path("models/planner"), help="the float32 planner's manifest or folder (default: %(default)s)")
    p.add_argument("--out", type=output_dir, required=True, help="folder for the int8 planner.onnx + planner.json")
    p.set_defaults(func=run_quantize_planner)


def run_quantize_planner(args: argparse.Namespace) -> int:
    """Quantize, print where the model went."""
    from insactor.planners.quantize import quantize_planner

    command = getattr(args, "command_line", None) or shlex.join(["insactor", *sys.argv[1:]])
    manifest = quantize_planner(args.model, args.out, command)
    print(f"int8 planner written to {manifest.parent} ({manifest.name})")
    return 0


def register(subparsers: argparse._SubParsersAction) -> dict[str, argparse._SubParsersAction]:
    """Add `plan`, `train planner`, `eval plans` and `quantize planner`; returns the `train` and `eval`
    subparsers for other commands."""
    add_plan(subparsers)
    groups = {}
    for name, help_text, add in (("train", "train a model", add_train_planner), ("eval", "evaluate a model", add_eval_plans),
                                 ("quantize", "quantize a trained model", add_quantize_planner)):
        parser = subparsers.add_parser(name, help=help_text)
        groups[name] = parser.add_subparsers(dest=name + "_target", required=True)
        add(groups[name])
    return groups

