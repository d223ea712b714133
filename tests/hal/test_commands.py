"""`emulate dynamixel` as a process, and the dry run of the hardware path against the sim."""

import dataclasses
import json
import signal
import subprocess
import sys

import pytest

from insactor.datasets.deepmimic import import_clip
from insactor.hal.dry_run import dry_run
from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.interface import HalState
from insactor.robot import builtin_robot_path, load_robot
from insactor.sim.clip_baseline import ClipTrackingBaseline
from insactor.sim.runner import RunOptions, make_world, run


@pytest.mark.parametrize("stop_signal", [signal.SIGTERM, signal.SIGINT])
def test_emulate_prints_the_port_first_serves_the_robot_and_exits_on_signal(dxl_robot, stop_signal):
    robot_file = str(builtin_robot_path("humanoid_dynamixel"))
    proc = subprocess.Popen([sys.executable, "-m", "insactor.cli", "emulate", "dynamixel", "--robot", robot_file],
                            stdout=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline().strip()
        second = proc.stdout.readline().strip()
        imu = proc.stdout.readline().strip()
        mapping = proc.stdout.readline().strip()
        assert first.startswith("port: /dev/pts/") and second.startswith("port: /dev/pts/") and imu.startswith("imu: /dev/pts/")
        ports = dict(item.split("=") for item in mapping.removeprefix("ports: ").split())
        assert ports == {"upper": first.removeprefix("port: "), "lower": second.removeprefix("port: "), "imu": imu.removeprefix("imu: ")}
        del ports["imu"]
        hal = DynamixelHal(dxl_robot, ports=ports)
        hal.connect()
        hal.arm()
        assert hal.state is HalState.ARMED
        hal.close()
    finally:
        proc.send_signal(stop_signal)
        assert proc.wait(timeout=20) == 0


def direct_sim_summary(seconds):
    robot = load_robot(builtin_robot_path("humanoid"))
    clip = import_clip("humanoid3d_walk", robot)
    options = RunOptions(seconds=seconds)
    world = make_world(robot, options)
    world.reset_to_qpos(clip.qpos[0], clip.qvel[0])
    return run(robot, world, ClipTrackingBaseline(clip, world.index.qpos_adr), options).as_json()


def test_dry_run_through_the_emulated_bytes_gives_the_sim_summary():
    robot = load_robot(builtin_robot_path("humanoid_dynamixel"))
    slow_replies = {"latency_timer_ms": 16.0, "retry_budget_ms": 25.0}
    robot = dataclasses.replace(robot, buses={n: dataclasses.replace(b, settings={**b.settings, **slow_replies})
                                              for n, b in robot.buses.items()})
    result = dry_run(robot, "humanoid3d_walk", RunOptions(seconds=1.0)).as_json()
    direct = direct_sim_summary(1.0)
    assert set(result) == set(direct)
    assert {k: result[k] for k in ("controller", "ticks", "control_hz", "physics_substeps")} == {
        k: direct[k] for k in ("controller", "ticks", "control_hz", "physics_substeps")}
    assert json.loads(json.dumps(result)) == result


def test_dry_run_through_emulated_can_motors_gives_the_sim_summary():
    robot = load_robot(builtin_robot_path("humanoid_can"))
    slow_replies = {"reply_timeout_ms": 20.0, "retry_budget_ms": 30.0, "motor_timeout_ms": 300.0}
    robot = dataclasses.replace(robot, buses={n: dataclasses.replace(b, settings={**b.settings, **slow_replies})
                                              for n, b in robot.buses.items()})
    result = dry_run(robot, "humanoid3d_walk", RunOptions(seconds=1.0)).as_json()
    assert set(result) == set(direct_sim_summary(1.0))
    assert result["ticks"] == 30
