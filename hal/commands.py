"""`insactor emulate dynamixel --robot FILE`: serve a robot's Dynamixel chains on pseudo-terminals.

Each Dynamixel bus of the robot becomes one pty, driven by a MuJoCo simulation of the robot that
steps in real time from the first torque-on (until then the robot is held, as on a stand). stdout: one `port: /dev/pts/N` line per bus in config order (the first line is
the first bus), then `ports: NAME=/dev/pts/N ...`, flushed; then it serves until SIGINT or SIGTERM.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from insactor.hal.emulators.dynamixel_chain import robot_chains
from insactor.hal.emulators.plant import MujocoPlant
from insactor.robot import builtin_robot_path, load_robot


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `emulate` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser("emulate", help="serve emulated servo buses driven by MuJoCo")
    p.add_argument("bus", choices=["dynamixel"], help="bus kind to emulate")
    p.add_argument("--robot", default=str(builtin_robot_path("humanoid_dynamixel")), help="robot config (TOML)")
    p.set_defaults(func=run_emulate)


def run_emulate(args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM; returns the exit code."""
    robot = load_robot(args.robot)
    plant = MujocoPlant(robot)
    chains = robot_chains(robot, plant)
    if not chains:
        print(f"{args.robot}: no dynamixel bus in this robot config", file=sys.stderr)
        return 2
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    physics = threading.Thread(target=plant.run_realtime, args=(stop,), name="physics", daemon=True)
    try:
        for chain in chains.values():
            chain.start()
        for chain in chains.values():
            print(f"port: {chain.port}")
        print("ports: " + " ".join(f"{name}={c.port}" for name, c in chains.items()), flush=True)
        physics.start()
        while not stop.wait(0.5):
            pass
    finally:
        stop.set()
        if physics.is_alive():
            physics.join()
        for chain in chains.values():
            chain.stop()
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
