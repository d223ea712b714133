"""One HAL cycle (read all + write all) for the 28-joint humanoid, printed as JSON.

- dynamixel: DynamixelHal on the two emulated chains of humanoid_dynamixel.toml, the emulator in
  a child process (as real servos are not in our process); also a cycle with one silent servo,
  to show the retries stay inside one control period;
- can: CanHal on the two virtual CAN buses of humanoid_can.toml, emulated motors in threads of
  this process (python-can's virtual bus is in-process only).
wall_ms is the cycle's wall time (includes waiting for the emulator); cpu_ms is the control
thread's CPU time in the cycle (time.thread_time): the HAL's software time plus dynamixel-sdk's
busy-wait for replies. load_avg_1m is the machine's load when the run ended (this VM is shared).
Run: python benchmarks/hal_cycle.py [--cycles N]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import time

import numpy as np

from insactor.hal.can.backend import CanHal
from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.emulators.can_motors import robot_motor_buses
from insactor.hal.emulators.dynamixel_chain import robot_chains
from insactor.hal.interface import Hal
from insactor.robot import builtin_robot_path, load_robot


def _percentiles_ms(samples_s: list[float]) -> dict[str, float]:
    a = np.array(samples_s) * 1000.0
    return {"p50": round(float(np.percentile(a, 50)), 3), "p99": round(float(np.percentile(a, 99)), 3),
            "max": round(float(a.max()), 3)}


def _cycles(hal: Hal, n: int) -> dict[str, dict[str, float]]:
    wall, cpu = [], []
    targets = hal.last_targets_rad.copy()
    for _ in range(n):
        w0, c0 = time.perf_counter(), time.thread_time()
        hal.read()
        hal.write(targets)
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - w0)
    return {"wall_ms": _percentiles_ms(wall), "cpu_ms": _percentiles_ms(cpu)}


def _serve_chains(robot_path: str, conn) -> None:
    chains = robot_chains(load_robot(robot_path))
    for c in chains.values():
        c.start()
    conn.send({name: c.port for name, c in chains.items()})
    while True:
        message = conn.recv()
        if message == "stop":
            break
        bus, servo_id = message
        chains[bus].servos[servo_id].faults.silent = True
        conn.send("ok")
    for c in chains.values():
        c.stop()


def bench_dynamixel(n: int) -> dict:
    path = str(builtin_robot_path("humanoid_dynamixel"))
    robot = load_robot(path)
    parent, child = mp.Pipe()
    proc = mp.get_context("spawn").Process(target=_serve_chains, args=(path, child), daemon=True)
    proc.start()
    hal = DynamixelHal(robot, ports=parent.recv())
    try:
        hal.connect()
        hal.arm()
        result = {"joints": hal.n_joints, "buses": len(hal.buses), "cycles": n, **_cycles(hal, n)}
        j = robot.joint("right_knee")
        parent.send((j.bus, j.id))
        parent.recv()
        faulty = max(robot.buses[j.bus].settings.get("fault_after_cycles", 3) - 1, 1)
        result["one_silent_servo"] = {"cycles": faulty, **_cycles(hal, faulty),
                                      "control_period_ms": round(1000.0 * robot.control_dt_s, 3)}
        return result
    finally:
        hal.close()
        parent.send("stop")
        proc.join(timeout=10)


def bench_can(n: int) -> dict:
    robot = load_robot(builtin_robot_path("humanoid_can"))
    channels = {name: f"bench-{name}" for name in robot.buses}
    motors = robot_motor_buses(robot, channels=channels)
    for m in motors.values():
        m.start()
    hal = CanHal(robot, channels=channels, interface="virtual")
    try:
        hal.connect()
        hal.arm()
        return {"joints": hal.n_joints, "buses": len(hal.buses), "cycles": n, **_cycles(hal, n)}
    finally:
        hal.close()
        for m in motors.values():
            m.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000)
    args = parser.parse_args()
    result = {"benchmark": "hal_cycle", "machine": f"{platform.machine()} {mp.cpu_count()} cpus",
              "dynamixel": bench_dynamixel(args.cycles), "can": bench_can(args.cycles)}
    result["load_avg_1m"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
