"""Command-line front ends of the node: `insactor sim "INSTRUCTION"`, `insactor deploy`, `insactor log summary`."""

from __future__ import annotations

import argparse
import dataclasses
import enum
import json
import os
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from insactor.errors import UserError
from insactor.hal.stop_signals import StopSignals
from insactor.node.config import PLANNER_MODES, FallRecovery, NodeConfig
from insactor.node.session import NodeOptions, build_node, open_telemetry, summary_json
from insactor.sim.pacing import SPIN_S

EMULATOR_SWITCH_INTERVAL_S = 0.0005
"""--emulate: the emulated servos answer from threads of this interpreter (real ones have their own
CPU); a short GIL switch interval lets them answer within the buses' reply timeouts."""


def _tune_interpreter_for_emulators(cpu: int | None) -> Callable[[], None]:
    """--emulate: a short GIL switch interval, and the process on one CPU (`--cpu`, else the first it
    may use): handing the GIL between the emulators' threads on two cores can delay their replies
    past the buses' reply timeouts, and the HAL would fault. Returns what undoes both."""
    interval, cpus = sys.getswitchinterval(), os.sched_getaffinity(0)
    sys.setswitchinterval(EMULATOR_SWITCH_INTERVAL_S)
    os.sched_setaffinity(0, {cpu if cpu is not None else min(cpus)})

    def restore() -> None:
        sys.setswitchinterval(interval)
        os.sched_setaffinity(0, cpus)

    return restore


ARM_PROMPT = "arm the robot (torque on, start-up into the first plan pose)? type 'arm': "


def add_run_options(p: argparse.ArgumentParser, sim_only: str = "") -> None:
    """The options of any run on the humanoid (`sim` both ways, `deploy`); `sim_only` prefixes the
    help of those that need the simulator (deploy: "emulated: ")."""
    from insactor.argtypes import duration_s, output_file, seed

    controller = p.add_mutually_exclusive_group()
    controller.add_argument("--skills", type=Path, help="skill model folder (default: the robot's committed full model)")
    controller.add_argument("--open-loop-pd", action="store_true",
                            help="a baseline in the skill model's place: the plan's joint angles as PD targets, no feedback")
    p.add_argument("--seconds", type=duration_s, default=10.0, help="seconds to run (default: %(default)s)")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--headless", action="store_true", help=f"{sim_only}as fast as possible (the default)")
    pace.add_argument("--realtime", action="store_true", help="paced to the wall clock")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--perturb", action="store_true", help=f"{sim_only}throw a 2 kg box at the character every second "
                   "(at another robot the same throw scaled to its size and mass)")
    p.add_argument("--render", type=output_file, metavar="FILE.mp4", help=f"{sim_only}write an offscreen video")
    p.add_argument("--viewer", action="store_true", help=f"{sim_only}open MuJoCo's passive viewer (needs a display)")
    p.add_argument("--json", action="store_true", help="print a JSON summary as the last line")


def frame_hook(world, video, viewer, typed, stop=None) -> Callable[[], bool]:
    """The per-tick hook: a video frame, a viewer sync; False (stop) when the viewer closes, `quit`
    is typed or (`stop`, a hal.stop_signals.StopSignals) a stop signal came."""
    def on_tick() -> bool:
        if stop is not None and stop.requested:
            return False
        if video is not None:
            video.capture(world.data)
        if viewer is not None:
            if not viewer.is_running():
                return False
            viewer.sync()
        return typed is None or not typed.stopped.is_set()
    return on_tick


def add_node_options(p: argparse.ArgumentParser, simulated: bool = True) -> None:
    """The options that `sim` (with an instruction) and `deploy` share; `simulated` adds the
    sim-only `--recover`."""
    from insactor.argtypes import cpu, nonnegative_float, output_file, positive_float, waypoint

    if simulated:
        p.add_argument("--recover", nargs="?", const="get-up", choices=[r.value for r in FallRecovery],
                       help="after a fall: get-up (the default of the flag) plans a get-up from where the character lies, "
                            "executes it and goes on with the instruction; reset puts it back on its feet where it lies "
                            "(an evaluation option). Without the flag a fall damps and ends the run")
    p.add_argument("--waypoint", type=waypoint, action="append", default=[], metavar="X,Y",
                   help="world x,y in m to walk to; repeat for several in a row (write --waypoint=-1,3 when x is negative)")
    p.add_argument("--interactive", action="store_true", help="read new instructions ('wp X,Y' adds a waypoint, 'quit') from the terminal")
    p.add_argument("--log", type=output_file, metavar="FILE.mcap", help="write every tick, plan and fault to an MCAP file")
    p.add_argument("--planner-model", type=Path, help="planner manifest or folder (default: models/planner)")
    p.add_argument("--planner-mode", choices=PLANNER_MODES, default="process", help="planner in a child process or a thread (default: %(default)s)")
    p.add_argument("--inner-hz", type=positive_float, help="inner loop rate interpolating PD targets (a multiple of the skill rate, e.g. 240)")
    p.add_argument("--cpu", type=cpu, help="pin the node to this CPU (paced runs)")
    p.add_argument("--spin-ms", type=nonnegative_float, default=SPIN_S * 1e3, metavar="MS",
                   help="busy-wait this last part of each paced wait instead of sleeping (default: %(default)g; "
                        "raise it where wake-ups run late, e.g. 2 on a VM; at most half the loop period)")


def node_options(args: argparse.Namespace) -> NodeOptions:
    """NodeOptions from parsed arguments."""
    return NodeOptions(instruction=args.instruction, waypoints_xy=tuple(args.waypoint), seconds=args.seconds,
                       perturb=args.perturb, seed=args.seed, render_path=args.render, viewer=args.viewer,
                       log_path=args.log, interactive=args.interactive, skills=args.skills, planner_model=args.planner_model)


def check_request(options: NodeOptions) -> None:
    """The instruction and the waypoints checked by the planner's own rules before anything starts
    (the run starts standing at the origin); UserError naming what breaks them."""
    from insactor.planners.sampler import check_waypoints
    from insactor.planners.text_encoder import clean_text

    clean_text(options.instruction)
    check_waypoints([np.asarray(w, dtype=float) for w in options.waypoints_xy], np.zeros(2))


def node_config(args: argparse.Namespace, robot) -> NodeConfig:
    """NodeConfig from parsed arguments (the inner rate is checked against the robot's rates)."""
    config = NodeConfig(planner_mode=args.planner_mode, inner_hz=args.inner_hz, seed=args.seed,
                        realtime=bool(args.realtime or args.viewer), recover=FallRecovery(args.recover) if getattr(args, "recover", None) else None,
                        spin_ms=args.spin_ms)
    config.inner_ratio(robot)
    config.check_spin(robot)
    return config


def _skill_model(args: argparse.Namespace, robot):
    from insactor.controller.commands import committed_skill_folder
    from insactor.controller.skill_model import SkillModel
    from insactor.node.policy import BoundSkill

    if args.open_loop_pd:
        from insactor.node.plan_pd import PlanPdBaseline

        return PlanPdBaseline(robot)
    return BoundSkill(SkillModel(args.skills or committed_skill_folder("full", robot), robot))


def _realtime_notes(args: argparse.Namespace, config: NodeConfig) -> None:
    if config.realtime:
        from insactor.node.realtime import prepare_realtime

        for note in prepare_realtime(args.cpu):
            print(note, file=sys.stderr, flush=True)


def _interactive(options: NodeOptions):
    if not options.interactive:
        return None
    from insactor.node.interactive import InteractiveInput

    print("interactive: type an instruction, 'wp X,Y' to add a waypoint, 'quit' to stop", file=sys.stderr, flush=True)
    return InteractiveInput(echo=lambda m: print(m, file=sys.stderr, flush=True))


def _report(result: dict, as_json: bool) -> None:
    if result["recover"] == "reset":
        status = f"{result['falls']} falls, each put back on its feet" + (f" (first at {result['fell_at_s']:.2f} s)" if result["fell"] else "")
    elif result["recover"] == "get-up" and result["fell"]:
        status = (f"{result['falls']} falls (first at {result['fell_at_s']:.2f} s), {result['getups']} got up"
                  + (", then it did not get up, run ended" if result["getup_failures"] else ""))
    else:
        status = f"fell at {result['fell_at_s']:.2f} s, run ended" if result["fell"] else "did not fall"
    wp = "" if result["waypoint_error_m"] is None else f", {result['waypoint_error_m']:.2f} m from the last waypoint"
    print(f"{result['ticks']} ticks, {result['replans']} plans requested, {result['plans_installed']} installed, {status}, "
          f"root at ({result['final_root_xy'][0]:.2f}, {result['final_root_xy'][1]:.2f}) m{wp}, "
          f"{result['realtime_factor']:.1f}x real time" + (f", safe state: {result['safe_state']}" if result["safe_state"] else ""),
          file=sys.stderr if as_json else sys.stdout, flush=True)
    if as_json:
        print(json.dumps(result), flush=True)


def run_sim_node(args: argparse.Namespace, robot) -> int:
    """`insactor sim "INSTRUCTION" ...`: the whole node on MuJoCo; a stop signal ends the run at the
    next tick with its summary."""
    from insactor.hal.stop_signals import StopRequested
    from insactor.node.backends import simulated
    from insactor.sim.runner import RunOptions, make_world, open_video, open_viewer

    options = node_options(args)
    check_request(options)
    config = node_config(args, robot)
    skill = _skill_model(args, robot)
    run_options = RunOptions(seconds=options.seconds, realtime=config.realtime, seed=options.seed, perturb=options.perturb,
                             render_path=options.render_path, viewer=options.viewer)
    world = make_world(robot, run_options)
    world.reset_standing()
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    telemetry = open_telemetry(options.log_path)
    stop = StopSignals()
    video, viewer, backend, node, result = None, None, None, None, None
    with stop:
        try:
            with stop.interruptible():
                video = open_video(world, run_options, robot, log)
                viewer = open_viewer(world) if options.viewer else None
                typed = _interactive(options)
                on_tick = frame_hook(world, video, viewer, typed, stop)
                backend = simulated(world, stop=stop)
                node = build_node(robot, backend, options, config, skill, telemetry, log=log, on_tick=on_tick,
                                  inputs=typed.queue if typed else None)
            print(f"controller: {skill.name}, planner: {config.planner_mode}", file=sys.stderr, flush=True)
            _realtime_notes(args, config)
            started = time.perf_counter()
            stats = node.run(options.seconds)
            wall_s = time.perf_counter() - started
            result = summary_json(node, stats, skill.name, world.root_xy(), float(world.data.time), wall_s, options, config,
                                  world.thrower.throws if world.thrower else 0,
                                  str(options.render_path) if video is not None else None)
            backend.close()
            result.update({**backend.safety.summary(), "stopped_by": stop.received})
            telemetry.write("summary", {"t_s": result["sim_seconds"], **result})
        except StopRequested:
            pass
        finally:
            if backend is not None:
                backend.close()
            if node is not None:
                node.planner.close()
            if video is not None:
                video.close()
            if viewer is not None:
                viewer.close()
            telemetry.close()
    if result is None:
        print(f"stopped by {stop.received} before the run started", flush=True)
        if args.json:
            print(json.dumps({"stopped_by": stop.received}), flush=True)
        return 0
    result["log_error"] = telemetry.error
    _report(result, args.json)
    return 0


def add_log(sub: argparse._SubParsersAction) -> None:
    """Add `insactor log summary FILE [--json]`."""
    log = sub.add_parser("log", help="read node telemetry (MCAP)")
    log_sub = log.add_subparsers(dest="log_command", required=True)
    p = log_sub.add_parser("summary", help="what a run did: instructions, replans, faults, timing percentiles")
    p.add_argument("file", type=Path, metavar="FILE.mcap")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run_log_summary)


def run_log_summary(args: argparse.Namespace) -> int:
    """Print the summary of a telemetry file."""
    from insactor.node.log_summary import format_summary, summarize_log

    summary = summarize_log(args.file)
    print(json.dumps(summary.as_json()) if args.json else format_summary(summary))
    return 0


def add_deploy(sub: argparse._SubParsersAction) -> None:
    """Add `insactor deploy --robot FILE [--emulate] "INSTRUCTION" [...]`."""
    from insactor.argtypes import positive_float

    p = sub.add_parser("deploy", help="run the node on servos through the HAL safety states (--emulate: on emulated buses)")
    p.add_argument("instruction", help='what to do, e.g. "walk like a zombie"')
    p.add_argument("--robot", type=Path, required=True, help="hardware robot config (e.g. configs/robots/humanoid_dynamixel.toml)")
    p.add_argument("--emulate", action="store_true", help="the robot's buses emulated byte for byte, driven by MuJoCo")
    p.add_argument("--arm", action="store_true", help="arm without asking (otherwise a prompt asks)")
    p.add_argument("--soft-start-s", type=positive_float,
                   help="ramp from the measured pose into the first plan pose (default: the robot config's safety.soft_start_s)")
    p.add_argument("--no-gantry", dest="gantry", action="store_false",
                   help="with --emulate: soft start standing on the floor instead of hanging in a gantry (the emulated "
                        "robot's root is held during the soft start by default and let go when the run starts)")
    p.add_argument("--true-root-state", action="store_true",
                   help="with --emulate, a diagnostic: the policy sees the emulated robot's true root pose and velocity "
                        "instead of the estimator's (the joints still come from the buses)")
    p.add_argument("--ideal-imu", action="store_true",
                   help="with --emulate, a diagnostic: an emulated OpenCR reports the simulator's exact orientation, gyro and "
                        "accelerometer instead of the OP3 board's noisy, filtered registers")
    add_run_options(p, "emulated: ")
    add_node_options(p, simulated=False)
    p.set_defaults(func=run_deploy)


def _ask_to_arm(args: argparse.Namespace, stop: StopSignals) -> None:
    if args.arm:
        return
    if not sys.stdin.isatty():
        raise UserError("not armed: pass --arm (stdin is not a terminal, so there is no one to ask)")
    if (stop.ask(ARM_PROMPT) or "").strip().lower() != "arm":
        raise UserError("not armed: the operator declined; torque stays off")


def _pose_line(joints, imu, robot) -> str:
    from insactor.hal.safety import tilt_rad

    q = joints.positions_rad
    k = int(np.argmax(np.abs(q)))
    tilt = f", IMU tilt {tilt_rad(imu.quat_wxyz):.3f} rad" if imu is not None else ", no IMU"
    return f"pose: {len(q)} joints, largest {robot.joints[k].name} {q[k]:+.3f} rad{tilt}"


def run_deploy(args: argparse.Namespace) -> int:
    """`insactor deploy`: connect, check, report, arm when asked, soft start, run, damp and torque off."""
    from insactor.hal.interface import ArmRefused, HalFault
    from insactor.robot import load_robot

    robot = load_robot(args.robot)
    if not robot.buses:
        raise UserError(f"{robot.path}: buses: none configured; deploy needs a hardware config such as configs/robots/humanoid_dynamixel.toml")
    if not args.emulate:
        args.realtime = True
    try:
        return _deploy(args, robot)
    except ArmRefused as exc:
        raise UserError(f"arm refused: {exc}") from None
    except HalFault as exc:
        print(f"insactor: hardware fault, robot put in the safe state: {exc}", file=sys.stderr)
        return 1


def _report_connection(safety, robot, log) -> list[str]:
    """Report the connected buses and the pose; the bus kinds."""
    kinds = sorted({b.kind for b in robot.buses.values()})
    calibrated = f"; offset_rad of {len(robot.calibrated_joints)} joints from {robot.offsets_path}" if robot.offsets_path else ""
    log(f"connected: {len(robot.joints)} servos answered on {len(robot.buses)} {'/'.join(kinds)} buses ({', '.join(robot.buses)}){calibrated}")
    log(_pose_line(safety.hal.read(), safety.hal.read_imu(), robot))
    return kinds


def _check_hardware(robot, log) -> int:
    """Real buses without an IMU: connect, check every servo and report the pose, then stop before
    arming, since the state estimator needs an IMU."""
    from insactor.hal.rig import hardware_rig
    from insactor.hal.safety import SafetyLayer

    safety = SafetyLayer(hardware_rig(robot).hal)
    try:
        safety.connect()
        _report_connection(safety, robot, log)
    finally:
        safety.shutdown("hardware check finished")
    raise UserError(f"not armed: {robot.path} has no [imu] table and the state estimator needs an IMU; the buses check "
                    "out (above). Add one (see configs/robots/humanoid_dynamixel.toml), or run with --emulate")


class DeployPhase(enum.Enum):
    """Where a deploy is, for the report of a stop: nothing is powered before STANDING (SOFT_START
    for a robot without a standing phase)."""

    CONNECTING = "connecting"
    ASKING_TO_ARM = "asking to arm"
    FIRST_PLAN = "waiting for the first plan"
    STANDING = "standing"
    SOFT_START = "soft start"
    RUNNING = "running"


_SIMULATOR_OPTIONS = (("render", "--render"), ("viewer", "--viewer"), ("perturb", "--perturb"), ("true_root_state", "--true-root-state"),
                      ("ideal_imu", "--ideal-imu"))


class _Plant:
    """The simulated side of an emulated deploy: the world, the plant the emulators drive, the
    video and the viewer (either may be None)."""

    def __init__(self, robot, options: NodeOptions, realtime: bool, log):
        from insactor.hal.emulators.plant import MujocoPlant
        from insactor.sim.runner import RunOptions, make_world, open_video, open_viewer

        self.run_options = RunOptions(seconds=options.seconds, realtime=realtime, seed=options.seed, perturb=options.perturb,
                                      render_path=options.render_path, viewer=options.viewer)
        self.world = make_world(robot, self.run_options)
        self.world.reset_standing()
        self.plant = MujocoPlant(self.world)
        self.video = open_video(self.world, self.run_options, robot, log)
        self.viewer = open_viewer(self.world) if options.viewer else None

    def true_root(self) -> tuple[np.ndarray, np.ndarray]:
        """The simulated robot's root pose (7) and velocity (6)."""
        layout = self.world.layout
        return self.world.data.qpos[layout.root_qpos].copy(), self.world.data.qvel[layout.root_qvel].copy()

    def close(self) -> None:
        """Finish the video and close the viewer."""
        if self.video is not None:
            self.video.close()
        if self.viewer is not None:
            self.viewer.close()


def _armed_line(config, gain_scale: float) -> str:
    """The log line of arming: the gain torque came on at and the start-up ahead."""
    standing = f"standing over {config.standing_s:g} s as the gain ramps to full, then " if config.standing_s > 0 else ""
    return f"armed at {gain_scale:.0%} gain: {standing}soft start over {config.soft_start_s:g} s into the first plan pose"


def _standing_line(startup, gain_scale: float) -> str:
    """The log line at the end of the standing phase: its ticks, the gain reached, the pose error."""
    error = "" if startup.standing_error_rad is None else f", largest joint error {startup.standing_error_rad:.3f} rad from the standing pose"
    return f"standing: {startup.standing_ticks} ticks into the standing pose, gain {gain_scale:.0%}{error}"


def _deploy(args: argparse.Namespace, robot) -> int:
    """Every way out (the end, a fault, a bug, a stop signal in any phase) runs the same shutdown:
    torque off on every bus it reaches first, then the planner, the emulators and the log."""
    from insactor.hal.interface import HalFault
    from insactor.hal.emulators.opencr_firmware import OpenCrImuModel
    from insactor.hal.rig import emulated_rig, hardware_rig
    from insactor.hal.safety import SafetyLayer, SafetyState
    from insactor.hal.stop_signals import StopRequested
    from insactor.node.backends import EstimatedState, HalBackend
    from insactor.node.estimator import StateEstimator

    options = node_options(args)
    config = node_config(args, robot)
    safety_config = robot.safety if args.soft_start_s is None else dataclasses.replace(robot.safety, soft_start_s=args.soft_start_s)
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    if not args.emulate:
        for attr, flag in _SIMULATOR_OPTIONS:
            if getattr(args, attr):
                raise UserError(f"{flag} needs --emulate: there is no simulator behind the real robot")
        if not robot.imu:
            return _check_hardware(robot, log)
    check_request(options)
    telemetry = open_telemetry(options.log_path)
    stop = StopSignals()
    sim, untune, rig, backend, node, result, fault = None, None, None, None, None, None, None
    phase = DeployPhase.CONNECTING
    with stop:
        try:
            with stop.interruptible():
                skill = _skill_model(args, robot)
                sim = _Plant(robot, options, config.realtime, log) if args.emulate else None
                untune = _tune_interpreter_for_emulators(args.cpu) if sim is not None else None
                opencr_model = None if args.ideal_imu else OpenCrImuModel(seed=options.seed)
                rig = (emulated_rig(robot, sim.plant, simulation_clock=not config.realtime, opencr_model=opencr_model)
                       if sim is not None else hardware_rig(robot))
                clock = time.monotonic if config.realtime else (lambda: float(sim.world.data.time))
                safety = SafetyLayer(rig.hal, safety_config, clock=clock, stop=stop)
                true_root = sim.true_root if sim is not None and args.true_root_state else None
                state = EstimatedState(StateEstimator(robot), true_root, sim.true_root if sim is not None else None)
                backend = HalBackend(safety, state, sim.plant.step if sim is not None else None)
                rig.start()
                safety.connect()
                phase = DeployPhase.FIRST_PLAN if args.arm else DeployPhase.ASKING_TO_ARM
                kinds = _report_connection(safety, robot, log)
                _ask_to_arm(args, stop)
                typed = _interactive(options)
                on_tick = frame_hook(*((sim.world, sim.video, sim.viewer) if sim is not None else (None, None, None)), typed)
                phase = DeployPhase.FIRST_PLAN
                node = build_node(robot, backend, options, config, skill, telemetry, log=log, on_tick=on_tick,
                                  inputs=typed.queue if typed else None)
                first = node.prime()
            log(f"first plan: {first.targets.frames} frames from the measured pose; controller: {skill.name}, planner: {config.planner_mode}")
            first_pose = first.targets.parts.hinges[0]
            standing = safety_config.standing_s > 0
            phase = DeployPhase.STANDING if standing else DeployPhase.SOFT_START
            safety.arm()
            log(_armed_line(safety_config, safety.startup.gain_scale_at_arming))
            if sim is not None and args.gantry:
                sim.plant.hold_root()
            if standing:
                node.soft_start(safety_config.standing_s, first_pose)
                if not backend.closed:
                    phase = DeployPhase.SOFT_START
                    log(_standing_line(safety.startup, safety.hal.gain_scale))
            soft_ticks = node.soft_start(safety_config.soft_start_s, first_pose) if not backend.closed else 0
            if sim is not None:
                sim.plant.release_root()
            state.errors.clear()
            started = time.perf_counter()
            stats = node.stats
            if not backend.closed:
                phase = DeployPhase.RUNNING
                log(f"soft start: {soft_ticks} ticks into the first plan pose; running")
                if sim is None:
                    _realtime_notes(args, config)
                stats = node.run(options.seconds)
            wall_s = time.perf_counter() - started
            estimated_xy = backend.state.estimator.data.qpos[:2]
            result = summary_json(node, stats, skill.name, sim.world.root_xy() if sim is not None else estimated_xy,
                                  robot.seconds_of(stats.ticks), wall_s, options, config,
                                  sim.world.thrower.throws if sim is not None and sim.world.thrower else 0,
                                  str(options.render_path) if sim is not None and sim.video is not None else None)
            result.update({"buses": kinds, "startup": safety.startup.as_json(), "soft_start_ticks": soft_ticks,
                           "gantry": bool(sim is not None and args.gantry),
                           "imu": robot.imu.get("driver", "mujoco") if robot.imu else "mujoco",
                           "root_state": "true (diagnostic)" if true_root is not None else "estimated",
                           "estimated_final_root_xy": [float(v) for v in estimated_xy]})
            if sim is not None:
                opencr = robot.imu.get("driver") == "opencr"
                result.update({"emulated_imu": "measured-like" if opencr and not args.ideal_imu else "ideal",
                               "estimator_error": state.errors.summary()})
        except StopRequested:
            pass
        except HalFault as exc:
            fault = str(exc)
        finally:
            if backend is not None:
                if fault is None and backend.safety.state is SafetyState.FAULT:
                    fault = backend.safety.reason
                backend.close()
            if node is not None:
                node.planner.close()
            if rig is not None:
                rig.stop()
            if sim is not None:
                sim.close()
            if untune is not None:
                untune()
            ended = {"stopped_by": stop.received, "stopped_in": phase.value if stop.requested else None,
                     "hardware_fault": fault, "faulted_in": phase.value if fault is not None else None, "log_error": telemetry.error,
                     **(backend.safety.summary() if backend is not None else {"hal": None, "safety": None})}
            summary = {**(result or {}), **ended}
            telemetry.write("summary", {"t_s": summary.get("sim_seconds", 0.0), **summary})
            telemetry.close()
    if backend is not None:
        log(f"safety: {backend.safety.state.value} ({backend.safety.reason})")
    if fault is not None:
        log(f"insactor: hardware fault while {phase.value}, robot put in the safe state: {fault}")
        if args.json:
            print(json.dumps({**(result or {}), **ended}), flush=True)
        return 1
    if result is None:
        print(f"stopped by {stop.received} while {phase.value}; torque off", flush=True)
        if args.json:
            print(json.dumps(ended), flush=True)
        return 0
    result.update(ended)
    _report(result, args.json)
    return 0
