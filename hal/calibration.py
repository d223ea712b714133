"""`insactor calibrate --robot FILE`: joint zero offsets and ranges of motion of a Dynamixel robot,
measured by hand with torque off, written to the config's offsets file; and ROBOTIS's offset.yaml
in and out.

Torque is turned off on every servo first and read back (Torque Enable 0 on each, else nothing is
measured); nothing is ever powered. The user holds the robot in the reference pose (`--pose
standing`: the config's `[standing_pose_rad]`, joints it leaves out at 0; `--pose zero`: every
joint at 0, for the OP3 ROBOTIS's position 2048 with straight limbs), the present positions are
read (the median of POSE_READS reads) and each joint's offset is what makes them read as the
reference angles: offset_rad = offset_rad now + direction * (measured - reference), the motor
angle at joint angle 0 (`motor_rad = direction * joint_rad + offset_rad`, ticks = zero_ticks +
motor_rad * ticks_per_rad: exact to one tick). Then the user moves every joint through its range by
hand while present positions are sampled (until Enter, or for `--seconds S`); a joint recorded more
than RANGE_TOLERANCE_RAD outside its `range_rad` (with the new offsets) is refused and nothing is
written. Offsets that would put a joint's range out of its servo's reach are a ConfigError.

The offsets file is `<config stem>.offsets.toml` beside the config (`insactor.robot.offsets_file_of`):
`[offset_rad]` (joint -> rad) and `[recorded_range_rad]` (joint -> [lowest, highest] rad, for
reference); loading the config replaces those joints' offset_rad. Every way out (done, refused,
a fault, Ctrl-C or another stop signal) turns torque off again, reads it back and closes the ports.
"""

from __future__ import annotations

import argparse
import json
import re
import select
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from insactor.argtypes import duration_s, output_file
from insactor.errors import ConfigError, UserError
from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.dynamixel.config import TickMap, dynamixel_buses
from insactor.hal.interface import ARM_TOLERANCE_RAD, HalFault
from insactor.hal.robotis_offsets import read_robotis_offsets, robotis_shift_rad, robotis_yaml
from insactor.hal.stop_signals import StopRequested, StopSignals
from insactor.robot import RobotConfig, load_robot, offsets_file_of, with_offsets

POSES = ("standing", "zero")
POSE_READS = 5
SAMPLE_PERIOD_S = 0.02
RANGE_TOLERANCE_RAD = ARM_TOLERANCE_RAD
"""How far a recorded range may pass the config's range_rad (arming allows as much)."""


@dataclass(frozen=True)
class Calibration:
    """What one calibration measured, by joint name: the offset_rad that reads the reference pose
    as its angles, and the range of motion recorded by hand (lowest, highest; rad, with those offsets)."""

    offsets_rad: dict[str, float]
    recorded_range_rad: dict[str, tuple[float, float]]


def reference_pose_rad(robot: RobotConfig, pose: str) -> np.ndarray:
    """The joint angles of the reference pose (`standing` or `zero`), in config order."""
    return np.array(robot.standing_positions_rad) if pose == "standing" else np.zeros(len(robot.joints))


def measure(hal: DynamixelHal, reference_rad: np.ndarray, done: Callable[[], bool]) -> Calibration:
    """Offsets from the pose held now, then the range of motion sampled every SAMPLE_PERIOD_S until
    `done()` (the pose's reads count as samples). `hal` is connected with torque off."""
    joints = hal.robot.joints
    reads = np.array([hal.read().positions_rad for _ in range(POSE_READS)])
    direction = np.array([j.direction for j in joints], dtype=np.float64)
    error_rad = np.median(reads, axis=0) - reference_rad  # what the offsets now read wrong, in joint angle
    offsets = np.array([j.offset_rad for j in joints]) + direction * error_rad
    lowest, highest = reads.min(axis=0), reads.max(axis=0)
    while not done():
        positions = hal.read().positions_rad
        lowest, highest = np.minimum(lowest, positions), np.maximum(highest, positions)
        time.sleep(SAMPLE_PERIOD_S)
    lowest, highest = lowest - error_rad, highest - error_rad  # read with the new offsets
    return Calibration({j.name: float(offsets[i]) for i, j in enumerate(joints)},
                       {j.name: (float(lowest[i]), float(highest[i])) for i, j in enumerate(joints)})


def check_ranges(robot: RobotConfig, calibration: Calibration) -> None:
    """UserError for the first joint recorded more than RANGE_TOLERANCE_RAD outside its range_rad."""
    for j in robot.joints:
        lo, hi = j.range_rad
        for value in calibration.recorded_range_rad[j.name]:
            if not lo - RANGE_TOLERANCE_RAD <= value <= hi + RANGE_TOLERANCE_RAD:
                raise UserError(f"joint {j.name!r} recorded at {value:.4f} rad, outside its range_rad [{lo:g}, {hi:g}] "
                                f"(tolerance {RANGE_TOLERANCE_RAD:g} rad): nothing written; check the reference pose, "
                                "its direction and range_rad")


def offsets_toml(robot: RobotConfig, calibration: Calibration, how: str) -> str:
    """The offsets file's text."""
    lines = [f"# Joint offsets of {robot.path.name}, {how}.",
             f"# Loading {robot.path.name} replaces these joints' offset_rad (docs/cli.md, insactor calibrate).",
             "", "[offset_rad]"]
    lines += [f"{_toml_key(name)} = {value!r}" for name, value in calibration.offsets_rad.items()]
    if calibration.recorded_range_rad:
        lines += ["", "[recorded_range_rad]"]
        lines += [f"{_toml_key(name)} = [{lo!r}, {hi!r}]" for name, (lo, hi) in calibration.recorded_range_rad.items()]
    return "\n".join(lines) + "\n"


def _toml_key(name: str) -> str:
    """A joint name as a TOML key: bare when it may be, else quoted."""
    return name if re.fullmatch(r"[A-Za-z0-9_-]+", name) else json.dumps(name)


def write_offsets(robot: RobotConfig, calibration: Calibration, how: str, refuse: Callable[[str, str], UserError]) -> Path:
    """Write the robot's offsets file after checking every servo reaches its range with those
    offsets (else `refuse(joint name, problem)` is raised and nothing written); returns its path."""
    path = offsets_file_of(robot.path)
    try:
        dynamixel_buses(with_offsets(robot, calibration.offsets_rad, path))
    except ConfigError as exc:
        raise refuse(exc.field.removeprefix("offset_rad."), exc.problem) from None
    path.write_text(offsets_toml(robot, calibration, how))
    return path


def _tick_maps(robot: RobotConfig) -> dict[str, TickMap]:
    """Every joint's tick map; UserError unless every joint is on a Dynamixel bus."""
    other = [b for b in robot.buses.values() if b.kind != "dynamixel"]
    if not robot.buses or other:
        raise UserError(f"{robot.path}: buses: insactor calibrate reads Dynamixel buses only, got "
                        f"{', '.join(f'{b.name} ({b.kind})' for b in other) or 'none'}")
    maps = {m.name: m for bus in dynamixel_buses(robot) for m in bus.joints}
    missing = [j.name for j in robot.joints if j.name not in maps]
    if missing:
        raise UserError(f"{robot.path}: joint {missing[0]!r} is on no Dynamixel bus: insactor calibrate needs every joint on one")
    return maps


def import_robotis(robot: RobotConfig, path: Path) -> Path:
    """Write the robot's offsets file from a ROBOTIS offset.yaml (joints it leaves out keep their offset_rad)."""
    maps = _tick_maps(robot)
    offsets = {name: value - robotis_shift_rad(maps[name]) for name, value in read_robotis_offsets(path, robot.joint_names).items()}
    kept = {j.name: j.offset_rad for j in robot.joints if j.name not in offsets}
    refuse = lambda name, problem: ConfigError(path, f"offset.{name}", problem)  # noqa: E731
    return write_offsets(robot, Calibration({**kept, **offsets}, {}), f"imported from ROBOTIS's {path}", refuse)


def export_robotis(robot: RobotConfig, path: Path, reference_rad: np.ndarray) -> None:
    """Write the robot's offsets (its offsets file applied) as a ROBOTIS offset.yaml, the reference
    pose as its init_pose_for_offset_tuner (ROBOTIS's joint angle: direction times insactor's)."""
    maps = _tick_maps(robot)
    offsets = {j.name: j.offset_rad + robotis_shift_rad(maps[j.name]) for j in robot.joints}
    pose = {j.name: j.direction * float(reference_rad[i]) for i, j in enumerate(robot.joints)}
    path.write_text(robotis_yaml(offsets, pose, f"ROBOTIS offset.yaml of {robot.path.name}, exported by insactor calibrate"))


def _refuse_measured(name: str, problem: str) -> UserError:
    return UserError(f"joint {name!r}: the measured offset_rad {problem}: nothing written; is the robot held in the reference pose?")


def _confirm_torque_off(hal: DynamixelHal) -> None:
    """UserError unless every servo reads Torque Enable 0."""
    on = {name: value for name, value in hal.torque_enables().items() if value != 0}
    if on:
        name, value = next(iter(on.items()))
        raise UserError(f"torque off not confirmed on joint {name!r} (Torque Enable reads {value}): nothing measured")


def _until_enter_or(seconds: float | None) -> Callable[[], bool]:
    """done(): True once --seconds have passed, or (without them) once a line came on stdin."""
    if seconds is not None:
        end_s = time.monotonic() + seconds
        return lambda: time.monotonic() >= end_s
    return lambda: bool(select.select([sys.stdin], [], [], 0)[0]) and sys.stdin.readline() is not None


def calibrate_on_bus(robot: RobotConfig, pose: str, seconds: float | None, log: Callable[[str], None]) -> Path:
    """The whole calibration on the robot's buses; returns the offsets file written. Torque is off
    and read back before anything is measured and again on the way out, and the ports are closed."""
    _tick_maps(robot)
    if seconds is None and not sys.stdin.isatty():
        raise UserError("stdin is not a terminal, so no one can press Enter: pass --seconds S to record for S seconds")
    hal = DynamixelHal(robot)
    connected = False
    stop = StopSignals()
    with stop:
        try:
            with stop.interruptible():
                hal.connect()
                connected = True
                hal.torque_off()
                _confirm_torque_off(hal)
                log(f"torque off on {len(robot.joints)} servos (read back)")
                where = "[standing_pose_rad]" if pose == "standing" else "every joint at 0"
                if seconds is None and stop.ask(f"hold the robot in the reference pose ({where}), then press Enter: ") is None:
                    raise UserError("stdin closed before Enter: nothing written")
                else:
                    log(f"reading the reference pose ({where})")
                log("move every joint through its whole range by hand" +
                    (", then press Enter" if seconds is None else f" ({seconds:g} s)"))
                calibration = measure(hal, reference_pose_rad(robot, pose), _until_enter_or(seconds))
            check_ranges(robot, calibration)
            path = write_offsets(robot, calibration, f"written by insactor calibrate (reference pose: {where})", _refuse_measured)
            for j in robot.joints:
                lo, hi = calibration.recorded_range_rad[j.name]
                log(f"{j.name}: offset_rad {calibration.offsets_rad[j.name]:+.4f}, recorded [{lo:+.3f}, {hi:+.3f}] "
                    f"of range_rad [{j.range_rad[0]:g}, {j.range_rad[1]:g}]")
            return path
        except StopRequested:
            raise UserError(f"stopped by {stop.received}: nothing written") from None
        except HalFault as exc:
            raise UserError(f"hardware fault: {exc}: nothing written") from None
        finally:
            _shut(hal, log, connected)


def _shut(hal: DynamixelHal, log: Callable[[str], None], connected: bool) -> None:
    """Torque off again and read it back (reported, not raised) when the buses were connected; close the ports."""
    try:
        if connected:
            hal.torque_off()
            _confirm_torque_off(hal)
    except (HalFault, UserError, OSError) as exc:
        log(f"torque off not confirmed: {exc}")
    except Exception:
        hal.close()
        raise
    hal.close()


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `calibrate` subcommand."""
    p = subparsers.add_parser("calibrate", help="measure joint offsets and ranges by hand (torque off); ROBOTIS offset.yaml in and out")
    p.add_argument("--robot", type=Path, required=True, help="robot config on Dynamixel buses (TOML)")
    p.add_argument("--pose", choices=POSES, default="standing",
                   help="reference pose: the config's [standing_pose_rad] (default) or every joint at 0")
    p.add_argument("--seconds", type=duration_s, help="record the ranges for S seconds instead of until Enter (no prompt)")
    p.add_argument("--import-robotis", type=Path, metavar="OFFSET.yaml", help="write the offsets file from ROBOTIS's offset.yaml (no bus)")
    p.add_argument("--export-robotis", type=output_file, metavar="OFFSET.yaml", help="write the offsets as ROBOTIS's offset.yaml (no bus)")
    p.set_defaults(func=run_calibrate)


def run_calibrate(args: argparse.Namespace) -> int:
    """`insactor calibrate`: on the bus, or importing / exporting ROBOTIS's offset.yaml."""
    log = lambda m: print(m, flush=True)  # noqa: E731
    robot = load_robot(args.robot)
    if args.import_robotis is None and args.export_robotis is None:
        log(f"wrote {calibrate_on_bus(robot, args.pose, args.seconds, log)}")
        return 0
    if args.seconds is not None:
        raise UserError("--seconds is for measuring on the bus; --import-robotis and --export-robotis use no bus")
    if args.import_robotis is not None:
        log(f"wrote {import_robotis(robot, args.import_robotis)}")
        robot = load_robot(args.robot)
    if args.export_robotis is not None:
        export_robotis(robot, args.export_robotis, reference_pose_rad(robot, args.pose))
        log(f"wrote {args.export_robotis}")
    return 0
