"""Node performance on MuJoCo, printing one JSON object.

Parts (`--parts`, default all but `profile`):
- `headless`: node speed vs real time, with the planner on the same core (the headless node waits
  for each plan at its due tick) and of the loop alone (that waiting taken out); the same from CPU
  time (the loop process's, and the planner worker's), which a shared core does not inflate;
- `profile`: the headless run with timers on its parts: where the wall time goes per simulated
  second (physics, reading the state and its features, target features, skill model, housekeeping,
  waiting for plans);
- `paced`: skill-tick lateness at the 30 Hz skill rate, paced, the planner replanning every
  `--every-s` (a new instruction each time);
- `inner`: the same with an inner loop at `--inner-hz` (skill and inner-tick lateness);
- `modes`: the `inner` run with the planner in a process and in a thread.
Plan latency is as the node sees it (request sent to result polled). Paced runs pin the loop to
`--cpu` and ask for SCHED_FIFO. Every run recovers from falls (`FallRecovery.RESET`: back on its feet,
replan), so the whole run is controlled motion. Run it as `taskset -c 1 python
benchmarks/node_performance.py --cpu 1`.
"""

from __future__ import annotations

import argparse
import json
import os

from insactor.evaluation.bench_node import public, run_node
from insactor.sim.pacing import SPIN_S


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--parts", nargs="+", default=["headless", "paced", "inner", "modes"],
                   choices=["headless", "profile", "paced", "inner", "modes"])
    p.add_argument("--headless-s", type=float, default=60.0, help="simulated seconds of the headless run")
    p.add_argument("--paced-s", type=float, default=30.0, help="seconds of each paced run")
    p.add_argument("--every-s", type=float, default=1.0, help="a new instruction this often in paced runs (s)")
    p.add_argument("--headless-every-s", type=float, default=5.0, help="a new instruction this often in the headless run (s)")
    p.add_argument("--inner-hz", type=float, default=480.0)
    p.add_argument("--cpu", type=int, default=1)
    p.add_argument("--spin-ms", type=float, default=SPIN_S * 1e3, help="busy-wait before each paced deadline (ms)")
    args = p.parse_args()
    out = {"cpus": sorted(os.sched_getaffinity(0)), "load_avg_before": round(os.getloadavg()[0], 2)}
    if "headless" in args.parts:
        out["headless"] = public(run_node("process", args.headless_s, args.headless_every_s, None, False, None))
    if "profile" in args.parts:
        out["profile"] = public(run_node("process", args.headless_s, args.headless_every_s, None, False, None, profile=True))
    if "paced" in args.parts:
        out["paced"] = public(run_node("process", args.paced_s, args.every_s, None, True, args.cpu, spin_ms=args.spin_ms))
    if "inner" in args.parts:
        out["inner"] = public(run_node("process", args.paced_s, args.every_s, args.inner_hz, True, args.cpu, spin_ms=args.spin_ms))
    if "modes" in args.parts:
        out["modes"] = {m: public(run_node(m, args.paced_s, args.every_s, args.inner_hz, True, args.cpu, spin_ms=args.spin_ms)) for m in ("process", "thread")}
    out["load_avg_after"] = round(os.getloadavg()[0], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
