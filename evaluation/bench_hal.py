"""HAL cycle (read all + write all) of the 28-joint humanoid on both emulated buses (the measurement of
benchmarks/hal_cycle.py, whose docstring explains every figure, and of `insactor bench`)."""

from __future__ import annotations

import dataclasses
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
from insactor.percentiles import percentile_summary
from insactor.robot import RobotConfig, builtin_robot_path, load_robot

SILENT_CYCLES = 2  # a silent servo is held this long before the default fault_after_cycles (3) faults
STALL_TOLERANT_DXL = {"fault_after_cycles": 1000}
STALL_TOLERANT_CAN = {"fault_after_cycles": 1000, "motor_timeout_ms": 1000.0}


def _stall_tolerant(robot: RobotConfig, settings: dict) -> RobotConfig:
    """The robot with `settings` on every bus: a VM stall then costs slow cycles (in p99/max), not a fault."""
    buses = {name: dataclasses.replace(b, settings={**b.settings, **settings}) for name, b in robot.buses.items()}
    return dataclasses.replace(robot, buses=buses)


def _percentiles_ms(samples_s: list[float]) -> dict[str, float]:
    """p50, p99 and max of durations given in s, in ms to 0.001 ms."""
    return percentile_summary(np.array(samples_s) * 1000.0, digits=3)


def _cycles(hal: Hal, n: int) -> dict[str, dict[str, float]]:
    """Wall and calling-thread CPU percentiles of n cycles (read all + write all)."""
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
    """The emulated chains in a child process: answers "cpu" (its CPU time), (bus, id) (silence that
    servo) and "stop"."""
    chains = robot_chains(load_robot(robot_path))
    for c in chains.values():
        c.start()
    conn.send({name: c.port for name, c in chains.items()})
    while True:
        message = conn.recv()
        if message == "stop":
            break
        if message == "cpu":
            conn.send(time.process_time())
            continue
        bus, servo_id = message
        chains[bus].servos[servo_id].faults.silent = True
        conn.send("ok")
    for c in chains.values():
        c.stop()


def bench_dynamixel(n: int) -> dict:
    """n cycles of DynamixelHal on the emulated chains (in a child process), then two with one silent servo."""
    path = str(builtin_robot_path("humanoid_dynamixel"))
    robot = _stall_tolerant(load_robot(path), STALL_TOLERANT_DXL)
    parent, child = mp.Pipe()
    proc = mp.get_context("spawn").Process(target=_serve_chains, args=(path, child), daemon=True)
    proc.start()
    hal = DynamixelHal(robot, ports=parent.recv())
    try:
        hal.connect()
        hal.arm()
        parent.send("cpu")
        emulator_cpu0_s = parent.recv()
        result = {"joints": hal.n_joints, "buses": len(hal.buses), "cycles": n, **_cycles(hal, n)}
        parent.send("cpu")
        result["emulator_cpu_ms_per_cycle"] = round(1000.0 * (parent.recv() - emulator_cpu0_s) / n, 3)
        j = robot.joint("right_knee")
        parent.send((j.bus, j.id))
        parent.recv()
        result["one_silent_servo"] = {"cycles": SILENT_CYCLES, **_cycles(hal, SILENT_CYCLES),
                                      "control_period_ms": round(1000.0 * robot.control_dt_s, 3)}
        return result
    finally:
        hal.close()
        parent.send("stop")
        proc.join(timeout=10)


def bench_read_modes(n: int) -> dict:
    """cpu_ms of n Fast Sync Read and n plain Sync Read cycles, alternating on one HAL, and their ratio."""
    path = str(builtin_robot_path("humanoid_dynamixel"))
    conn, child = mp.Pipe()
    emulator = mp.get_context("spawn").Process(target=_serve_chains, args=(path, child), daemon=True)
    emulator.start()
    hal = DynamixelHal(_stall_tolerant(load_robot(path), STALL_TOLERANT_DXL), ports=conn.recv())
    cpu_s: dict[bool, list[float]] = {True: [], False: []}
    try:
        hal.connect()
        hal.arm()
        if not all(bus.fast for bus in hal.buses):
            raise RuntimeError("a bus fell back to plain Sync Read at connect")
        targets = hal.last_targets_rad.copy()
        for k in range(2 * n):
            fast = k % 2 == 0
            for bus in hal.buses:
                bus.fast = fast
            c0_s = time.thread_time()
            hal.read()
            hal.write(targets)
            cpu_s[fast].append(time.thread_time() - c0_s)
    finally:
        hal.close()
        conn.send("stop")
        emulator.join(timeout=10)
    fast_ms, plain_ms = _percentiles_ms(cpu_s[True]), _percentiles_ms(cpu_s[False])
    return {"cycles_each": n, "fast_sync_read": {"cpu_ms": fast_ms}, "sync_read": {"cpu_ms": plain_ms},
            "fast_vs_sync_read_cpu": {p: round(fast_ms[p] / plain_ms[p], 3) for p in ("p50", "p99")}}


def bench_can(n: int) -> dict:
    """n cycles of CanHal on virtual CAN with emulated motors, and the share spent in python-can."""
    robot = _stall_tolerant(load_robot(builtin_robot_path("humanoid_can")), STALL_TOLERANT_CAN)
    channels = {name: f"bench-{name}" for name in robot.buses}
    motors = robot_motor_buses(robot, channels=channels)
    for m in motors.values():
        m.start()
    hal = CanHal(robot, channels=channels, interface="virtual")
    try:
        hal.connect()
        hal.arm()
        process0_s, thread0_s = time.process_time(), time.thread_time()
        result = {"joints": hal.n_joints, "buses": len(hal.buses), "cycles": n, **_cycles(hal, n)}
        emulator_s = (time.process_time() - process0_s) - (time.thread_time() - thread0_s)
        result["emulator_cpu_ms_per_cycle"] = round(1000.0 * emulator_s / n, 3)
        result["python_can_cpu_ms_per_cycle"] = round(_python_can_share_ms(hal, max(n // 4, 1)), 3)
        return result
    finally:
        hal.close()
        for m in motors.values():
            m.stop()


def _python_can_share_ms(hal: CanHal, n: int) -> float:
    """Mean calling-thread CPU per cycle inside python-can's send/recv (a second pass of n cycles, those calls timed)."""
    spent_s = [0.0]

    def timed(call):
        def run(*args, **kwargs):
            t0_s = time.thread_time()
            try:
                return call(*args, **kwargs)
            finally:
                spent_s[0] += time.thread_time() - t0_s
        return run

    for bus in hal.buses:
        bus.can.send, bus.can.recv = timed(bus.can.send), timed(bus.can.recv)
    _cycles(hal, n)
    return 1000.0 * spent_s[0] / n


def hal_cycle(cycles: int = 2000) -> dict:
    """Both buses' cycle figures and the Fast Sync Read / plain Sync Read comparison, with the machine's load around the run."""
    result = {"machine": f"{platform.machine()} {mp.cpu_count()} cpus", "cpus": sorted(os.sched_getaffinity(0)),
              "load_avg_1m_start": round(os.getloadavg()[0], 2), "dynamixel": bench_dynamixel(cycles),
              "dynamixel_read_modes": bench_read_modes(cycles), "can": bench_can(cycles)}
    result["load_avg_1m_end"] = round(os.getloadavg()[0], 2)
    return result
