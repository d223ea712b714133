"""`insactor report DIR`: run the waypoint and instruction evaluations, the benchmark and a filmstrip,
then write DIR/report.md with the tables (ours next to the paper's), the PNG plots and the JSON of
every part (waypoint.json, instructions.json, bench.json)."""

from __future__ import annotations

import datetime
import json
import os
import platform
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from insactor.evaluation.bench import BenchConfig, bench_lines, run_bench
from insactor.evaluation.episodes import EpisodeResult, EpisodeSpec, Resources, run_episode
from insactor.evaluation.instructions import InstructionsConfig, run_instructions
from insactor.evaluation.plots import plot_filmstrip, plot_lateness, plot_tracking_error, plot_waypoint_goals
from insactor.evaluation.tables import families_table, instructions_table, waypoint_table
from insactor.evaluation.waypoint import VARIANTS, WaypointConfig, run_waypoint
from insactor.hashing import SHA256_PREFIX, file_sha256

FILM_TEXTS = ("a person walks forward", "walk like a zombie", "someone does a cartwheel")
FILM_FRAMES = 6


@dataclass(frozen=True)
class ReportConfig:
    """Everything the report runs."""

    waypoint: WaypointConfig = field(default_factory=WaypointConfig)
    instructions: InstructionsConfig = field(default_factory=lambda: InstructionsConfig(perturb=True))
    bench: BenchConfig = field(default_factory=BenchConfig)
    workers: int = 1
    evaluator_steps: int = 1000


def model_hashes() -> dict[str, str]:
    """sha256 (first 16 hex digits) of each committed ONNX model the evaluation runs."""
    root = Path(str(resources.files("insactor.models")))
    files = {"planner": root / "planner" / "planner.onnx", "skills full": root / "skills" / "full" / "skill.onnx",
             "skills no-latent": root / "skills" / "no-latent" / "skill.onnx"}
    return {name: file_sha256(path).removeprefix(SHA256_PREFIX)[:16] for name, path in files.items()}


def source_state() -> str:
    """The commit the code runs from, and the tracked files that differ from it."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True, check=True).stdout.strip()
        changed = subprocess.run(["git", "diff", "--name-only", "HEAD"], cwd=root, capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        return "not a git checkout"
    return f"commit `{commit}`" + (f", with uncommitted changes to {', '.join(f'`{c}`' for c in changed)}" if changed else ", clean")


def filmstrip(ticks: int) -> list[tuple[str, list[np.ndarray], list[float]]]:
    """Frames of the full system (no waypoint, seed 0) for each of FILM_TEXTS, evenly spaced over the episode."""
    res = Resources()
    at = tuple(int(t) for t in np.linspace(0, ticks - 1, FILM_FRAMES))
    strips = []
    for k, text in enumerate(FILM_TEXTS):
        r = run_episode(EpisodeSpec("film", k, 0, 0, text, "", ticks, film_ticks=at), res)
        fell = f", fell at {r.fell_at_s:.1f} s" if r.fell else ", did not fall"
        strips.append((f'"{text}"{fell}', r.frames, [res.robot.seconds_of(t + 1) for t in at]))
    return strips


def tracking_series(results: list[EpisodeResult]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per skill model, the per-tick root error and MPJPE of the language + waypoint episodes (full) and the DReCon-like ones."""
    out = {}
    for variant, label in ((VARIANTS[0].name, "full skills"), (VARIANTS[3].name, "no-latent skills")):
        mine = [r for r in results if r.spec.variant == variant]
        if mine:
            out[label] = (np.stack([r.root_error_m for r in mine]), np.stack([r.mpjpe_m for r in mine]))
    return out


def write_report(out_dir: Path, config: ReportConfig, command: str, log=print) -> Path:
    """Run every part, write the JSON, plots and report.md into `out_dir`; returns the report's path."""
    from insactor.evaluation.fidelity import FidelityScorer
    from insactor.planners.evaluator import EvaluatorConfig

    out_dir.mkdir(parents=True, exist_ok=True)
    source = source_state()
    walls = {}
    started = time.perf_counter()
    scorer = FidelityScorer.train(config.waypoint.ticks, EvaluatorConfig(steps=config.evaluator_steps))
    walls["evaluator training"] = time.perf_counter() - started
    log(f"evaluator trained in {walls['evaluator training']:.0f} s")
    t0 = time.perf_counter()
    waypoint, waypoint_results = run_waypoint(config.waypoint, config.workers, scorer)
    walls["waypoint"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    instructions, _ = run_instructions(config.instructions, config.workers, scorer)
    walls["instructions"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    bench = run_bench(config.bench)
    walls["bench"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    strips = filmstrip(config.waypoint.ticks)
    walls["filmstrip"] = time.perf_counter() - t0
    for name, data in (("waypoint", waypoint), ("instructions", instructions), ("bench", bench)):
        (out_dir / f"{name}.json").write_text(json.dumps(data, indent=1))
    plot_waypoint_goals(waypoint["per_episode"], [v.name for v in VARIANTS], waypoint["square_half_m"], waypoint["success_radius_m"],
                        out_dir / "waypoint_goals.png")
    plot_lateness(bench["loop_late_histogram"], bench["node_paced"]["loop_late_us"], 1e6 / 30.0, out_dir / "loop_lateness.png")
    plot_tracking_error(tracking_series(waypoint_results), 1 / 30.0, out_dir / "tracking_error.png")
    plot_filmstrip(strips, out_dir / "filmstrip.png")
    path = out_dir / "report.md"
    path.write_text(render_markdown(config, command, source, waypoint, instructions, bench, walls))
    return path


def render_markdown(config: ReportConfig, command: str, source: str, waypoint: dict, instructions: dict, bench: dict,
                    walls: dict[str, float]) -> str:
    """The report's text."""
    w, i = config.waypoint, config.instructions
    head = waypoint["variants"][0]
    timing = ", ".join(f"{k} {v:.0f} s" for k, v in walls.items())
    hashes = ", ".join(f"{k} `{v}`" for k, v in model_hashes().items())
    return f"""# insactor evaluation report

Written by `insactor report` on {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC,
{platform.machine()}, {len(os.sched_getaffinity(0))} of {os.cpu_count()} cores usable, {config.workers} worker(s).
Code: {source} (when the run started).
Models (sha256 of the ONNX files): {hashes}. Protocol and rows: `docs/evaluation.md`.

Command:

```
{command}
```

Time per part: {timing}, {sum(walls.values()) / 60:.1f} min in all.

## Headline against the paper

Waypoint heading, language + waypoint: success **{head['success_rate']['mean']:.3f}** (paper 0.907), falls
{head['fall_rate']['mean']:.3f}. Each cell below is ours (mean ± 95% t interval over {w.seeds} seed(s)) with the
paper's figure in brackets. The paper evaluates on HumanML3D/KIT-ML with its own evaluator; ours scores the
held-out paraphrases of the 20 DeepMimic clips with the retrieval evaluator trained on this corpus, so the
fidelity figures are comparable in direction, not in value: compare our rows with our real-clips row.

## Waypoint heading (Table 3)

{w.episodes} episodes per row and seed, {w.seeds} seed(s), goals uniform in the 6 x 6 m square, {w.ticks} ticks
({w.ticks / 30:.1f} s) per episode, perturbation {'on' if w.perturb else 'off'}. *success, no fall*: success by an
episode that did not fall (the paper's characters do not fall; a fallen body can lie within 0.5 m of a goal
near the start); *reached*: the pelvis came within 0.5 m of the goal at some tick (success needs it at the end).

{waypoint_table(waypoint)}

![waypoint goals](waypoint_goals.png)

## Instruction fidelity of the executed motion (Tables 1, 2 and 4)

{instructions['texts']} held-out paraphrases, {i.seeds} seed(s), {i.ticks} ticks each, {instructions['candidates']} R-precision
candidates. Paper figures: Table 2 (HumanML3D) for the full system and DReCon, Table 4 (KIT-ML) for the
high-/low-level-only rows.

{instructions_table(instructions)}

Per motion family (the clip each caption describes), the full system clean, over every seed; MPJPE
and root error over the ticks that tracked a plan:

{families_table(instructions, "full system")}

![tracking error](tracking_error.png)

![filmstrip](filmstrip.png)

## Run time (`insactor bench`)

{chr(10).join('- ' + line for line in bench_lines(bench))}

![loop lateness](loop_lateness.png)

The JSON of every part is beside this file: `waypoint.json`, `instructions.json`, `bench.json`.
"""
