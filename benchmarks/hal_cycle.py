"""One HAL cycle (read all + write all) for the 28-joint humanoid, printed as JSON.

- dynamixel: DynamixelHal on the two emulated chains of humanoid_dynamixel.toml, the emulator in
  a child process (as real servos are not in our process), reading with Fast Sync Read (the
  default); also a cycle with one silent servo, to show the retries stay inside one control period;
- dynamixel_read_modes: a second pass on a fresh emulator, one DynamixelHal whose buses switch
  between Fast Sync Read and plain Sync Read every cycle (the same load falls on both), n cycles
  each: cpu_ms of each (`fast_sync_read`, `sync_read`) and `fast_vs_sync_read_cpu`, the ratio of
  their p50 and p99 (below 1: Fast Sync Read costs less software time);
- can: CanHal on the two virtual CAN buses of humanoid_can.toml, emulated motors in threads of
  this process (python-can's virtual bus is in-process only).
Figures per path:
- cpu_ms: the calling (control) thread's CPU time per cycle (time.thread_time): our software time,
  i.e. the HAL, dynamixel-sdk's framing and CRC, python-can, and the system calls; the thread sleeps
  while it waits for replies, so waiting is not in it;
- wall_ms: the cycle's wall time: cpu_ms plus waiting for the emulator, which runs on the same
  cores (pin the run with taskset to see one core);
- emulator_cpu_ms_per_cycle: the emulator's CPU time per cycle (mean; child process for Dynamixel,
  the motor threads of this process for CAN): not our software, but in wall_ms on a shared core;
- can.python_can_cpu_ms_per_cycle: of cpu_ms, the mean spent inside python-can's send/recv on the
  virtual bus (deep copies and queues that stand in for the wire; a socketcan send is a system call),
  from a second pass with those calls timed.
load_avg_1m_start/_end: the machine's load around the run (this VM is shared); cpus: the affinity.
The bus settings tolerate VM stalls (fault_after_cycles 1000, CAN motor timeout 1 s): a stall shows
as slow cycles in p99/max instead of ending the run; a normal cycle's work is the same.
Run: taskset -c 0 python benchmarks/hal_cycle.py [--cycles N] (one core: the emulators share it)
"""

from __future__ import annotations

import argparse
import json

from insactor.evaluation.bench_hal import hal_cycle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=2000)
    args = parser.parse_args()
    print(json.dumps({"benchmark": "hal_cycle", **hal_cycle(args.cycles)}))


if __name__ == "__main__":
    main()
