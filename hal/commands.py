"""`insactor emulate dynamixel --robot FILE [--config-out FILE]`: serve a robot's Dynamixel chains
(and its WitMotion IMU, when the config has an `[imu]` table) on pseudo-terminals; and the
registration of `insactor calibrate` (hal/calibration.py).

Each Dynamixel bus of the robot becomes one pty, driven by a MuJoCo simulation of the robot that
steps in real time from the first torque-on (until then the robot is held, as on a stand); the IMU
streams that simulation's IMU sensors. stdout: one `port: /dev/pts/N` line per bus in config order
(the first line is the first bus), `imu: /dev/pts/N` when there is one, then `ports: NAME=/dev/pts/N
... [imu=/dev/pts/N]`, flushed; then it serves until SIGINT or SIGTERM. `--config-out` writes a copy
of the robot config with those ports, which `insactor deploy --robot` runs on as on the real robot.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from insactor.argtypes import output_file
from insactor.errors import UserError
from insactor.hal.emulators.served_robot import ServedRobot
from insactor.robot import builtin_robot_path, load_robot


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `emulate` and `calibrate` subcommands to an argparse subparsers object."""
    from insactor.hal import calibration

    calibration.register(subparsers)
    p = subparsers.add_parser("emulate", help="serve emulated servo buses driven by MuJoCo")
    p.add_argument("bus", choices=["dynamixel"], help="bus kind to emulate")
    p.add_argument("--robot", default=str(builtin_robot_path("humanoid_dynamixel")), help="robot config (TOML)")
    p.add_argument("--config-out", type=output_file, metavar="FILE.toml", help="write the robot config with the emulated ports here")
    p.set_defaults(func=run_emulate)


def run_emulate(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM; returns the exit code."""
    robot = load_robot(args.robot)
    served = ServedRobot(robot)
    if not served.chains:
        raise UserError(f"{args.robot}: no dynamixel bus in this robot config")
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        served.start()
        if args.config_out is not None:
            args.config_out.write_text(served.config_text())
        for port in served.ports.values():
            print(f"port: {port}")
        imu = served.imu
        if imu is not None:
            print(f"imu: {imu.port}")
        print("ports: " + " ".join(f"{name}={port}" for name, port in served.ports.items()) + (f" imu={imu.port}" if imu is not None else ""),
              flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        served.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (`python -m insactor.hal.commands emulate dynamixel ...`)."""
    parser = argparse.ArgumentParser(prog="insactor")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
