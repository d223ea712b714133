"""`insactor bench` end to end at tiny sizes: one JSON object with a median and a p99 for every figure."""

import json

from insactor.cli import main


def test_bench_prints_one_json_object_with_medians_and_p99s(capsys):
    argv = ["bench", "--plans", "1", "--ddim-steps", "2", "--skill-calls", "120", "--headless-s", "1", "--paced-s", "1", "--hal-cycles", "10", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"p50_ms", "p99_ms"} <= set(out["planner_latency_ms"]) and {"p50_ms", "p99_ms"} <= set(out["planner_latency_ms"]["without_waypoint"])
    assert {"p50_ms", "p99_ms", "without_waypoint", "p50_ratio_to_default"} <= set(out["planner_int8_latency_ms"])
    own = out["planner_latency_ms"]["ddim_steps"]
    rows = out["planner_latency_by_ddim_steps_ms"]
    assert set(rows) == {"2", str(own)} and out["config"]["ddim_steps"] == [2]
    for row in rows.values():
        assert {"p50_ms", "p99_ms", "without_waypoint"} <= set(row["default"]) and {"p50_ms", "p99_ms", "p50_ratio_to_default"} <= set(row["int8"])
    assert rows[str(own)]["default"] == {k: v for k, v in out["planner_latency_ms"].items() if k != "ddim_steps"}
    assert all({"p50", "p99"} <= set(out["skill_latency_us"][k]) for k in ("encoder_decoder_us", "features_us", "skill_tick_us"))
    assert {"p50", "p99"} <= set(out["node_paced"]["loop_late_us"])
    assert out["node_paced"]["ticks"] == 30 and out["node_headless"]["ticks"] == 30
    assert out["node_headless"]["realtime_factor"] > 0
    for bus in ("dynamixel", "can"):
        assert out["hal_cycle"][bus]["cycles"] == 10 and {"p50", "p99"} <= set(out["hal_cycle"][bus]["wall_ms"])
    modes = out["hal_cycle"]["dynamixel_read_modes"]
    assert modes["cycles_each"] == 10 and {"p50", "p99"} == set(modes["fast_vs_sync_read_cpu"])
    assert sum(out["loop_late_histogram"]["counts"]) == 30
