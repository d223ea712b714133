"""`insactor calibrate` against emulated servos whose joints sit off by known offsets: the emulator
serves a copy of the config with those offsets (the robot as built), the command runs on the config
as shipped (offset_rad 0), with the robot held in the reference pose. Run in this process through
`insactor.cli.main` on the ptys of the served robot."""

import dataclasses
import math
import os
import pty
import signal
import subprocess
import sys
import threading
import tomllib

import numpy as np
import pytest

from insactor.cli import main
from insactor.hal import calibration
from insactor.hal.dynamixel.backend import DynamixelHal
from insactor.hal.dynamixel.config import dynamixel_buses
from insactor.hal.emulators import dxl_wire
from insactor.hal.emulators.served_robot import ServedRobot
from insactor.robot import builtin_robot_path, load_robot, offsets_file_of

TICK_RAD = 2 * math.pi / 4096
SLOW_BUS = ("latency_timer_ms = 1.0", "latency_timer_ms = 16.0\nfault_after_cycles = 15")


def _injected(robot, reference_rad):
    """Offsets of 1..4 ticks (within every range's reach), each putting the reference pose on a whole
    tick (so the calibration must find it exactly): offset = ticks - direction * reference."""
    out = {}
    maps = {m.name: m for b in dynamixel_buses(robot) for m in b.joints}
    for i, j in enumerate(robot.joints):
        m = maps[j.name]
        motor_ticks = round(j.direction * reference_rad[i] * m.ticks_per_rad) + i % 4 + 1
        out[j.name] = motor_ticks / m.ticks_per_rad - j.direction * reference_rad[i]
    return out


class Bench:
    """A robot as built (the config with `injected` offsets) served on ptys, held at `pose_rad`, and
    the shipped config pointing at its ports (`config`)."""

    def __init__(self, robot, tmp_path, pose_rad, injected, edit=lambda text: text):
        self.robot = robot
        self.injected = injected
        built = dataclasses.replace(robot, joints=tuple(dataclasses.replace(j, offset_rad=injected[j.name]) for j in robot.joints))
        self.served = ServedRobot(built)
        self.set_pose(pose_rad)
        self.served.start()
        self.config = tmp_path / "robot.toml"
        self.config.write_text(edit(self.served.config_text().replace(*SLOW_BUS)))
        self.torque_seen: set[int] = set()
        self._stop = threading.Event()
        self._watch = threading.Thread(target=self._watch_torque, daemon=True)
        self._watch.start()

    def set_pose(self, pose_rad, joint=None):
        world = self.served.plant.world
        with self.served.plant.lock:
            for i, q in enumerate(pose_rad):
                if joint is None or i == joint:
                    world.data.qpos[world.index.qpos_adr[i]] = q

    def servos(self):
        return [s for c in self.served.chains.values() for s in c.servos.values() if s.id in {j.id for j in self.robot.joints}]

    def _watch_torque(self):
        while not self._stop.wait(0.002):
            self.torque_seen |= {s.value("torque_enable") for s in self.servos()}

    def fast_sync_reads(self):
        return sum(c.instructions[dxl_wire.FAST_SYNC_READ] for c in self.served.chains.values())

    def close(self):
        self._stop.set()
        self._watch.join()
        self.served.stop()


@pytest.fixture
def op3(tmp_path):
    robot = load_robot(builtin_robot_path("op3_dynamixel"))
    reference = np.array(robot.standing_positions_rad)
    bench = Bench(robot, tmp_path, reference, _injected(robot, reference))
    yield bench
    bench.close()


@pytest.fixture
def opened_hals(monkeypatch):
    """Every DynamixelHal the command makes."""
    made = []

    class Recorded(DynamixelHal):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(calibration, "DynamixelHal", Recorded)
    return made


def _op3_text():
    """op3_dynamixel.toml to copy elsewhere: its retargeting character's path made absolute."""
    text = builtin_robot_path("op3_dynamixel").read_text()
    return text.replace('character = "humanoid.toml"', f'character = "{builtin_robot_path("humanoid")}"')


def _calibrate(bench, capsys, *extra, seconds="0.3"):
    code = main(["calibrate", "--robot", str(bench.config), "--seconds", seconds, *extra])
    return code, capsys.readouterr()


def _written(bench):
    return tomllib.loads(offsets_file_of(bench.config).read_text())["offset_rad"]


def test_the_offsets_written_are_the_injected_ones(op3, capsys):
    code, out = _calibrate(op3, capsys)
    assert code == 0, out.err
    assert _written(op3) == pytest.approx(op3.injected, abs=1e-12)


def test_loading_the_config_puts_them_into_offset_rad(op3, capsys):
    _calibrate(op3, capsys)
    robot = load_robot(op3.config)
    assert {j.name: j.offset_rad for j in robot.joints} == _written(op3)
    assert (robot.offsets_path, robot.calibrated_joints) == (offsets_file_of(op3.config), frozenset(robot.joint_names))


def test_torque_enable_reads_0_on_every_servo_throughout_and_the_ports_end_closed(op3, capsys, opened_hals):
    _calibrate(op3, capsys)
    for chain in op3.served.chains.values():
        chain.settle()
    assert op3.torque_seen == {0}
    assert [s.value("torque_enable") for s in op3.servos()] == [0] * 20
    assert [bus.port.is_open for hal in opened_hals for bus in hal.buses] == [False]


def test_a_goal_then_lands_on_the_emulated_servo_where_it_was_commanded(op3, capsys):
    _calibrate(op3, capsys)
    robot = load_robot(op3.config)
    target = np.array(robot.standing_positions_rad) + 0.1
    hal = DynamixelHal(robot, ports=op3.served.ports)
    try:
        hal.connect()
        hal.arm()
        hal.write(target)
        hal.settle()
        goals = {s.id: s.value("goal_position") for s in op3.servos()}
    finally:
        hal.close()
    built = {m.id: m for b in dynamixel_buses(op3.served.robot) for m in b.joints}
    landed = np.array([built[j.id].joint_rad(goals[j.id]) for j in robot.joints])
    assert np.abs(landed - target).max() <= TICK_RAD / 2


def test_a_range_recorded_beyond_the_config_is_refused_and_nothing_is_written(op3, capsys, opened_hals):
    knee = op3.robot.joint_names.index("l_knee")
    moved_ticks = round((op3.robot.joint("l_knee").range_rad[1] + 0.1) / TICK_RAD)
    moved_rad = moved_ticks * TICK_RAD - op3.injected["l_knee"]
    start = op3.fast_sync_reads()

    def move_after_the_pose_reads():
        while op3.fast_sync_reads() <= start + calibration.POSE_READS:
            threading.Event().wait(0.002)
        op3.set_pose([moved_rad] * len(op3.robot.joints), joint=knee)

    mover = threading.Thread(target=move_after_the_pose_reads, daemon=True)
    mover.start()
    code, out = _calibrate(op3, capsys)
    mover.join(timeout=5)
    assert code == 2
    assert out.err == (f"insactor: error: joint 'l_knee' recorded at {moved_rad:.4f} rad, outside its range_rad "
                       "[-2.3562, 2.5831] (tolerance 0.05 rad): nothing written; check the reference pose, its direction "
                       "and range_rad\n")
    assert not offsets_file_of(op3.config).exists()
    assert op3.torque_seen == {0} and [bus.port.is_open for hal in opened_hals for bus in hal.buses] == [False]


def test_mirrored_servos_and_a_moved_zero_tick_are_calibrated_in_the_configs_convention(tmp_path, capsys):
    robot = load_robot(builtin_robot_path("humanoid_dynamixel"))
    text = builtin_robot_path("humanoid_dynamixel").read_text()
    moved = next(j for j in robot.joints if j.direction == -1)
    index = robot.joint_names.index(moved.name)
    head, _, rest = text.partition(f'name = "{moved.name}"')
    text = head + f'name = "{moved.name}"' + rest.replace("zero_ticks = 2048", "zero_ticks = 1900", 1)
    source = tmp_path / "built" / "humanoid_dynamixel.toml"
    source.parent.mkdir()
    source.write_text(text)
    (source.parent / "humanoid.xml").symlink_to(builtin_robot_path("humanoid").parent / "humanoid.xml")
    robot = load_robot(source)
    maps = {m.name: m for b in dynamixel_buses(robot) for m in b.joints}
    assert (maps[moved.name].direction, maps[moved.name].zero_ticks) == (-1, 1900)
    held = np.array(robot.standing_positions_rad) + 0.02
    bench = Bench(robot, tmp_path, held, _injected(robot, held))
    try:
        code, out = _calibrate(bench, capsys, "--pose", "zero")
    finally:
        bench.close()
    assert code == 0, out.err
    expected = {name: off + j.direction * 0.02 for (name, off), j in zip(bench.injected.items(), robot.joints)}
    assert _written(bench) == pytest.approx(expected, abs=1e-12)


def test_the_robotis_yaml_round_trips(tmp_path, capsys):
    config = tmp_path / "op3.toml"
    config.write_text(_op3_text())
    robot = load_robot(config)
    offsets = {j.name: (i - 10) * 0.0007 for i, j in enumerate(robot.joints)}
    offsets_file_of(config).write_text("[offset_rad]\n" + "".join(f"{k} = {v!r}\n" for k, v in offsets.items()))
    yaml = tmp_path / "offset.yaml"
    assert main(["calibrate", "--robot", str(config), "--export-robotis", str(yaml)]) == 0
    offsets_file_of(config).unlink()
    assert main(["calibrate", "--robot", str(config), "--import-robotis", str(yaml)]) == 0
    assert {j.name: j.offset_rad for j in load_robot(config).joints} == offsets


def test_a_robotis_yaml_naming_an_unknown_joint_is_refused(tmp_path, capsys):
    yaml = tmp_path / "offset.yaml"
    yaml.write_text("offset:\n  r_sho_pitch: 0.01\n  r_tail: 0.02\ninit_pose_for_offset_tuner:\n  r_sho_pitch: 0.0\n")
    code = main(["calibrate", "--robot", str(builtin_robot_path("op3_dynamixel")), "--import-robotis", str(yaml)])
    assert (code, capsys.readouterr().err) == (
        2, f"insactor: error: {yaml}: offset.r_tail: no joint of that name in the robot config's [[joints]]\n")


def test_ctrl_c_while_recording_ends_torque_off_with_the_ports_closed_and_nothing_written(op3, capsys, opened_hals):
    start = op3.fast_sync_reads()

    def interrupt_after_the_pose_reads():
        while op3.fast_sync_reads() <= start + calibration.POSE_READS:
            threading.Event().wait(0.002)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt_after_the_pose_reads, daemon=True).start()
    code, out = _calibrate(op3, capsys, seconds="5")
    assert (code, out.err) == (2, "insactor: error: stopped by SIGINT: nothing written\n")
    assert not offsets_file_of(op3.config).exists()
    assert op3.torque_seen == {0} and [bus.port.is_open for hal in opened_hals for bus in hal.buses] == [False]


def test_an_offset_that_puts_a_range_out_of_the_servos_reach_is_refused_and_nothing_is_written(op3, capsys):
    op3.set_pose(np.zeros(len(op3.robot.joints)))  # not the standing pose: l_sho_pitch reads 0.534 rad off
    code, out = _calibrate(op3, capsys)
    offset = round(op3.injected["l_sho_pitch"] / TICK_RAD) * TICK_RAD + 0.534072
    lo, hi = (2048 + (q + offset) / TICK_RAD for q in (-3.1241, 3.1241))
    assert code == 2
    assert out.err == (f"insactor: error: joint 'l_sho_pitch': the measured offset_rad {offset!r} is out of the servo's reach: "
                       f"range_rad [-3.1241, 3.1241] maps to ticks {math.ceil(lo)}..{math.floor(hi)}, outside 0..4095 "
                       "(one revolution in position mode): nothing written; is the robot held in the reference pose?\n")
    assert not offsets_file_of(op3.config).exists()


def test_a_bus_lost_while_recording_is_one_line_with_the_ports_closed_and_nothing_written(op3, capsys, opened_hals):
    start = op3.fast_sync_reads()

    def unplug_after_the_pose_reads():
        while op3.fast_sync_reads() <= start + calibration.POSE_READS:
            threading.Event().wait(0.002)
        op3.served.chains["main"].unplug()

    threading.Thread(target=unplug_after_the_pose_reads, daemon=True).start()
    code, out = _calibrate(op3, capsys, seconds="5")
    lines = out.err.splitlines()
    assert code == 2 and len(lines) == 1
    assert lines[0].startswith("insactor: error: hardware fault: bus 'main': serial port error")
    assert lines[0].endswith(": nothing written")
    assert out.out.splitlines()[-1].startswith("torque off not confirmed: bus 'main': serial port error")
    assert not offsets_file_of(op3.config).exists()
    assert op3.torque_seen == {0} and [bus.port.is_open for hal in opened_hals for bus in hal.buses] == [False]


def test_on_a_terminal_enter_ends_the_pose_step_and_the_recording(op3):
    controller, terminal = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "insactor.cli", "calibrate", "--robot", str(op3.config)],
                            stdin=terminal, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    os.close(terminal)
    try:
        os.write(controller, b"\n\n")  # a terminal hands over one line per read: one for each step
        out, err = proc.communicate(timeout=60)
    finally:
        os.close(controller)
    assert proc.returncode == 0, err
    assert "hold the robot in the reference pose ([standing_pose_rad]), then press Enter: " in out
    assert _written(op3) == pytest.approx(op3.injected, abs=1e-12)


def test_the_emulators_config_carries_the_offsets_the_emulated_servos_have(tmp_path):
    config = tmp_path / "op3.toml"
    config.write_text(_op3_text())
    offsets_file_of(config).write_text("[offset_rad]\nl_knee = 0.0123\n")
    served = ServedRobot(load_robot(config))
    try:
        emulated = tmp_path / "emulated.toml"
        emulated.write_text(served.config_text())
    finally:
        for chain in served.chains.values():
            chain.stop()
    assert [j.offset_rad for j in load_robot(emulated).joints] == [0.0123 if j.name == "l_knee" else 0.0 for j in served.robot.joints]
