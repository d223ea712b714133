"""`insactor bench`: the run-time figures in one JSON object, medians and p99s: planner latency (the
default model and its int8 copy, plan by plan in turn, at the default's DDIM steps and at each of
`BenchConfig.ddim_steps`), skill tick latency (features + inference), skill-loop lateness (paced), node speed vs real time (headless) and the
HAL cycle on both emulated buses. Each part is the measurement of its benchmarks/ script."""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class BenchConfig:
    """Sizes of each part."""

    plans: int = 30
    ddim_steps: tuple[int, ...] = (3, 5)
    """DDIM step counts the planners are also timed at, beside the default model's own."""
    skill_calls: int = 5000
    headless_s: float = 20.0
    paced_s: float = 15.0
    instruction_every_s: float = 5.0
    hal_cycles: int = 2000
    cpu: int | None = None


def run_bench(config: BenchConfig = BenchConfig()) -> dict:
    """Every part; the paced run's lateness histogram is kept under "loop_late_histogram" for the report."""
    from insactor.evaluation.bench_hal import hal_cycle
    from insactor.evaluation.bench_node import histogram_bins, public, run_node
    from insactor.evaluation.bench_planner import planner_latency
    from insactor.evaluation.bench_skill import skill_latency
    from insactor.planners.sampler import INT8_MODEL_DIR

    out = {"benchmark": "insactor bench", "config": asdict(config), "cpus": sorted(os.sched_getaffinity(0)),
           "load_avg_1m_start": round(os.getloadavg()[0], 2)}
    planner = planner_latency(plans=config.plans, steps=config.ddim_steps, baseline=INT8_MODEL_DIR)
    own = planner["model_ddim_steps"]
    by_steps = {}
    for n, row in planner["ddim_steps"].items():
        int8, ratios = row.pop("baseline"), row.pop("p50_ratio_to_baseline")
        by_steps[n] = {"default": row, "int8": {**int8, "p50_ratio_to_default": {k: round(1.0 / v, 3) for k, v in ratios.items()}}}
    out["planner_latency_ms"] = {"ddim_steps": own, **by_steps[str(own)]["default"]}
    out["planner_int8_latency_ms"] = {"ddim_steps": own, **by_steps[str(own)]["int8"]}
    out["planner_latency_by_ddim_steps_ms"] = by_steps
    out["skill_latency_us"] = skill_latency(calls=config.skill_calls, cpu=config.cpu)
    headless = run_node("process", config.headless_s, config.instruction_every_s, None, False, None)
    out["node_headless"] = public(headless)
    paced = run_node("process", config.paced_s, config.instruction_every_s, None, True, config.cpu)
    out["node_paced"] = public(paced)
    out["loop_late_histogram"] = histogram_bins(paced["_node"].stats.loop_late)
    out["hal_cycle"] = hal_cycle(config.hal_cycles)
    out["load_avg_1m_end"] = round(os.getloadavg()[0], 2)
    return out


def bench_lines(result: dict) -> list[str]:
    """The headline figures as lines of text."""
    p, q, skill = result["planner_latency_ms"], result["planner_int8_latency_ms"], result["skill_latency_us"]
    s, tick = skill["encoder_decoder_us"], skill["skill_tick_us"]
    h, r = result["node_headless"], result["node_paced"]
    late = r["loop_late_us"]
    lines = [
        f"planner ({p['ddim_steps']} DDIM steps), waypoint plans: p50 {p['p50_ms']:.1f} ms, p99 {p['p99_ms']:.1f} ms; "
        f"without a waypoint: p50 {p['without_waypoint']['p50_ms']:.1f} ms, p99 {p['without_waypoint']['p99_ms']:.1f} ms",
        f"planner int8 copy: waypoint plans p50 {q['p50_ms']:.1f} ms, p99 {q['p99_ms']:.1f} ms; without a waypoint: "
        f"p50 {q['without_waypoint']['p50_ms']:.1f} ms, p99 {q['without_waypoint']['p99_ms']:.1f} ms "
        f"(x{q['p50_ratio_to_default']['waypoint']:.2f} / x{q['p50_ratio_to_default']['without_waypoint']:.2f} the default model's p50s)",
        f"skill tick (features + inference): p50 {tick['p50']:.0f} us, p99 {tick['p99']:.0f} us; inference alone: p50 {s['p50']:.0f} us, p99 {s['p99']:.0f} us",
        f"node headless: {h['realtime_factor']:.1f}x real time ({h['loop_only_realtime_factor']:.1f}x without waiting for plans)",
        f"skill loop lateness (paced, 30 Hz): p50 {late['p50']:.0f} us, p99 {late['p99']:.0f} us, {r['missed_deadlines']} missed of {r['ticks']}",
    ]
    for n, row in result["planner_latency_by_ddim_steps_ms"].items():
        d, q = row["default"], row["int8"]
        lines.append(f"planner at {n} DDIM steps, p99 with / without a waypoint: default {d['p99_ms']:.1f} / "
                     f"{d['without_waypoint']['p99_ms']:.1f} ms, int8 copy {q['p99_ms']:.1f} / {q['without_waypoint']['p99_ms']:.1f} ms")
    for bus in ("dynamixel", "can"):
        c = result["hal_cycle"][bus]
        lines.append(f"HAL cycle {bus}: wall p50 {c['wall_ms']['p50']:.2f} ms, p99 {c['wall_ms']['p99']:.2f} ms; "
                     f"cpu p50 {c['cpu_ms']['p50']:.2f} ms, p99 {c['cpu_ms']['p99']:.2f} ms")
    ratio = result["hal_cycle"]["dynamixel_read_modes"]["fast_vs_sync_read_cpu"]
    lines.append(f"Fast Sync Read / plain Sync Read cpu: p50 {ratio['p50']:.3f}, p99 {ratio['p99']:.3f}")
    return lines
