"""The ROBOTIS OP3's bus cycle (configs/robots/op3_dynamixel.toml: 20 XM430-W350 and the OpenCR on one
bus at 2 Mbit/s), printed as JSON: what one control cycle costs on the wire and in software, and
the largest control rate the bus allows, against ROBOTIS's 8 ms (125 Hz) cycle.

- read: DynamixelHal's read of the 20 servos' Present Velocity + Present Position (one Fast Sync
  Read) plus the OpenCR's 20-byte sensor block (one Read), and `read_imu()`; write: one Sync Write
  of the 20 Goal Positions. The emulated chain runs in a child process (as the servos are not in
  our process), without a plant (the servos sit at their goals, the OpenCR level and still);
- wire: the bytes each way per cycle as counted on the emulated wire (the chain's `bytes_in` /
  `bytes_out`), the time they take at the bus's baud rate with 10 bits per byte (8N1), plus
  ROBOTIS's Return Delay Time of 2 us (dxl_init_OP3.yaml) before each status packet or Fast Sync
  Read block; `transactions` is how many request-reply exchanges a cycle makes: each also waits
  for the USB adapter to hand the reply over (up to its latency timer, 1 ms as configured; the
  OpenCR's own USB bridge: a 1 ms USB frame), which `max_control_hz` shows with and without;
- software: the control thread's CPU time per read, per write and per cycle (time.thread_time:
  the HAL, dynamixel-sdk's framing and CRC, the system calls; the thread sleeps while it waits),
  p50/p99/max; `wall_ms` adds waiting for the emulator on the same cores;
- software.transfer and bulk_read.transfer: the read's bus transfers alone (the SDK's
  framing, CRC and system calls, nothing decoded), alternating cycle by cycle so the same load
  falls on both: the HAL's Fast Sync Read plus the OpenCR's Read, against the alternative of one
  Bulk Read of the 20 servos and the OpenCR (dynamixel-sdk's GroupBulkRead, as ROBOTIS's framework
  reads the OP3), whose bytes and wire time `bulk_read` gives too.
Run: taskset -c 0 python benchmarks/op3_bus_cycle.py [--cycles N] (one core: the emulator shares it)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing as mp
import os
import time

import numpy as np
from dynamixel_sdk import COMM_SUCCESS, GroupBulkRead

from insactor.hal.dynamixel.backend import PRESENT_BLOCK_ADDRESS, PRESENT_BLOCK_BYTES, DynamixelHal
from insactor.hal.dynamixel.fast_sync_read import fast_sync_read_rx, fast_sync_read_tx
from insactor.hal.emulators.dynamixel_chain import robot_chains
from insactor.hal.imu import opencr
from insactor.percentiles import percentile_summary
from insactor.robot import RobotConfig, builtin_robot_path, load_robot

BITS_PER_BYTE = 10  # 8N1: start bit, 8 data bits, stop bit
RETURN_DELAY_US = 2.0  # ROBOTIS's Return Delay Time 1 (x 2 us) for the OP3
ROBOTIS_CYCLE_MS = 8.0
ADAPTER_LATENCY_MS = 1.0
WARMUP_CYCLES = 50


def _serve(robot_path: str, conn) -> None:
    """The OP3's chain in a child process: answers "wire" (bytes in and out once every byte sent so far
    is handled), "cpu" and "stop"."""
    (chain,) = robot_chains(load_robot(robot_path)).values()
    chain.start()
    conn.send(chain.port)
    while (message := conn.recv()) != "stop":
        if message == "wire":
            chain.settle()
            conn.send((chain.bytes_in, chain.bytes_out))
        else:
            conn.send(time.process_time())
    chain.stop()


def _ms(samples_s: list[float]) -> dict[str, float]:
    return percentile_summary(np.array(samples_s) * 1000.0, digits=3)


class _Wire:
    """Bytes on the emulated wire between two marks, and their time at the baud rate."""

    def __init__(self, conn, baudrate: int):
        self.conn = conn
        self.baudrate = baudrate
        self._mark = self._counts()

    def _counts(self) -> tuple[int, int]:
        self.conn.send("wire")
        return self.conn.recv()

    def since_mark(self, times: int, status_packets: int) -> dict:
        """Per time: bytes to and from the devices and the wire time, return delays included."""
        counts = self._counts()
        to_devices, from_devices = ((now - then) / times for now, then in zip(counts, self._mark))
        self._mark = counts
        wire_ms = (to_devices + from_devices) * BITS_PER_BYTE / self.baudrate * 1000.0 + status_packets * RETURN_DELAY_US / 1000.0
        return {"bytes_to_devices": to_devices, "bytes_from_devices": from_devices, "status_packets": status_packets,
                "wire_ms": round(wire_ms, 4)}


def _op3(cycles_tolerated: int) -> RobotConfig:
    robot = load_robot(builtin_robot_path("op3_dynamixel"))
    bus = robot.buses["main"]
    return dataclasses.replace(robot, buses={"main": dataclasses.replace(
        bus, settings={**bus.settings, "fault_after_cycles": cycles_tolerated})})


def _hal_cycles(hal: DynamixelHal, n: int) -> dict:
    read_s, write_s, cycle_s, wall_s = [], [], [], []
    targets = hal.last_targets_rad.copy()
    for _ in range(n):
        w0, c0 = time.perf_counter(), time.thread_time()
        hal.read()
        hal.read_imu()
        c1 = time.thread_time()
        hal.write(targets)
        c2 = time.thread_time()
        read_s.append(c1 - c0)
        write_s.append(c2 - c1)
        cycle_s.append(c2 - c0)
        wall_s.append(time.perf_counter() - w0)
    return {"read_cpu_ms": _ms(read_s), "write_cpu_ms": _ms(write_s), "cycle_cpu_ms": _ms(cycle_s), "cycle_wall_ms": _ms(wall_s)}


def _transfers(hal: DynamixelHal, n: int) -> dict[str, dict]:
    """CPU time of n of each read's bus transfers alone (the SDK's framing, CRC and system calls, no
    decoding into joint or IMU readings), alternating: the HAL's Fast Sync Read of the 20 servos
    plus a Read of the OpenCR, and one Bulk Read of all 21 with dynamixel-sdk's GroupBulkRead; a
    transfer that timed out (a stall of this shared machine: no retry here) is counted, not timed."""
    bus = hal.buses[0]
    ids, imu_id = bus.arrays.ids, bus.imu.config.id
    group = GroupBulkRead(bus.port, bus.ph)
    for servo_id in ids:
        group.addParam(servo_id, PRESENT_BLOCK_ADDRESS, PRESENT_BLOCK_BYTES)
    group.addParam(imu_id, opencr.SENSOR_BLOCK_ADDRESS, opencr.SENSOR_BLOCK_BYTES)
    cpu_s: dict[str, list[float]] = {"fast_sync_read_and_read": [], "bulk_read": []}
    failed = {name: 0 for name in cpu_s}
    for _ in range(n):
        c0 = time.thread_time()
        fast_sync_read_tx(bus.ph, bus.port, PRESENT_BLOCK_ADDRESS, PRESENT_BLOCK_BYTES, ids)
        blocks = fast_sync_read_rx(bus.ph, bus.port, PRESENT_BLOCK_BYTES, ids)
        _, result, _ = bus.ph.readTxRx(bus.port, imu_id, opencr.SENSOR_BLOCK_ADDRESS, opencr.SENSOR_BLOCK_BYTES)
        c1 = time.thread_time()
        bulk = group.txRxPacket()
        for servo_id in ids:
            group.getData(servo_id, PRESENT_BLOCK_ADDRESS, PRESENT_BLOCK_BYTES)
        group.getData(imu_id, opencr.SENSOR_BLOCK_ADDRESS, opencr.SENSOR_BLOCK_BYTES)
        c2 = time.thread_time()
        for name, ok, spent_s in (("fast_sync_read_and_read", blocks is not None and result == COMM_SUCCESS, c1 - c0),
                                  ("bulk_read", bulk == COMM_SUCCESS, c2 - c1)):
            if ok:
                cpu_s[name].append(spent_s)
            else:
                failed[name] += 1
    return {name: {"transfer_cpu_ms": _ms(samples), "failed": failed[name]} for name, samples in cpu_s.items()}


def op3_bus_cycle(cycles: int) -> dict:
    """The measurement (module docstring)."""
    robot = _op3(cycles_tolerated=1000)
    path = str(robot.path)
    conn, child = mp.Pipe()
    emulator = mp.get_context("spawn").Process(target=_serve, args=(path, child), daemon=True)
    emulator.start()
    imu = opencr.OpenCrImu(opencr.opencr_config(robot))
    hal = DynamixelHal(robot, imu=imu, ports={"main": conn.recv()})
    bus_settings = hal.buses[0].settings
    n_servos = len(hal.buses[0].joints)
    try:
        hal.connect()
        hal.arm()
        _hal_cycles(hal, WARMUP_CYCLES)
        wire = _Wire(conn, bus_settings.baudrate)
        conn.send("cpu")
        emulator_cpu0_s = conn.recv()
        software = _hal_cycles(hal, cycles)
        conn.send("cpu")
        emulator_cpu_ms = 1000.0 * (conn.recv() - emulator_cpu0_s) / cycles
        wire.since_mark(1, 0)
        hal.read()
        hal.read_imu()
        read_wire = wire.since_mark(1, n_servos + 1)  # the Fast Sync Read's blocks, the OpenCR's reply
        hal.write(hal.last_targets_rad)
        write_wire = wire.since_mark(1, 0)
        group = GroupBulkRead(hal.buses[0].port, hal.buses[0].ph)
        for servo_id in hal.buses[0].arrays.ids:
            group.addParam(servo_id, PRESENT_BLOCK_ADDRESS, PRESENT_BLOCK_BYTES)
        group.addParam(imu.config.id, opencr.SENSOR_BLOCK_ADDRESS, opencr.SENSOR_BLOCK_BYTES)
        group.txRxPacket()
        bulk_wire = wire.since_mark(1, n_servos + 1)
        transfers = _transfers(hal, cycles)
    finally:
        hal.close()
        conn.send("stop")
        emulator.join(timeout=10)
    ours_ms = read_wire["wire_ms"] + write_wire["wire_ms"]
    bulk_ms = bulk_wire["wire_ms"] + write_wire["wire_ms"]
    return {
        "robot": robot.name, "servos": n_servos, "imu": "opencr", "baudrate": bus_settings.baudrate,
        "cycles": cycles, "cpus": sorted(os.sched_getaffinity(0)), "load_avg_1m": round(os.getloadavg()[0], 2),
        "robotis_cycle_ms": ROBOTIS_CYCLE_MS,
        "wire": {"read": {**read_wire, "transactions": 2}, "write": {**write_wire, "transactions": 0},
                 "cycle_ms": round(ours_ms, 4), "share_of_8ms_cycle": round(ours_ms / ROBOTIS_CYCLE_MS, 3)},
        "software": {**software, "transfer": transfers["fast_sync_read_and_read"]},
        "emulator_cpu_ms_per_cycle": round(emulator_cpu_ms, 3),
        "max_control_hz": {"wire_only": round(1000.0 / ours_ms), "wire_and_1ms_adapter_latency_per_transaction":
                           round(1000.0 / (ours_ms + 2 * ADAPTER_LATENCY_MS))},
        "bulk_read": {**bulk_wire, "transactions": 1, "cycle_ms_with_the_write": round(bulk_ms, 4),
                      "transfer": transfers["bulk_read"],
                      "max_control_hz": {"wire_only": round(1000.0 / bulk_ms), "wire_and_1ms_adapter_latency_per_transaction":
                                         round(1000.0 / (bulk_ms + ADAPTER_LATENCY_MS))}},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000)
    args = parser.parse_args()
    print(json.dumps({"benchmark": "op3_bus_cycle", **op3_bus_cycle(args.cycles)}))


if __name__ == "__main__":
    main()
