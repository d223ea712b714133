"""MIT-mode CAN motors on python-can's virtual interface, optionally driving a MuJoCo plant.

Python entry point: `motors = robot_motor_buses(robot, plant, channels)` gives one
`MitMotorBus` per CAN bus of the robot (start() / stop() or a with-block); point `CanHal` at the
same channels with interface="virtual". Reply semantics follow real motors: every standard data
frame addressed to a motor (enter, exit, zero, command) is answered with its state (id, p, v,
torque, status) in its model's reply format, on its reply id (the master id or its own); in motor
mode a command sets torque = kp (p - q) + kd (v - qdot) + t_ff, carried to the joint through the
reduction; exit = limp; no command for `timeout_ms` in motor mode zeroes the command (limp) until
the next command. A Damiao motor's status reads 1 while enabled, 0 otherwise; bytes a reply format
has beyond the state (temperatures, bus voltage) are sent as 0.
"""

from __future__ import annotations

import threading
from collections import deque
import time
from typing import Callable
from dataclasses import dataclass

import can

from insactor.hal.can.config import MotorMap, can_buses
from insactor.hal.can.mit import (ENTER_MOTOR_MODE, EXIT_MOTOR_MODE, SET_ZERO, MitCommand, MitReply, StatusField,
                                  decode_command, encode_reply)
from insactor.hal.emulators.plant import MujocoPlant
from insactor.robot import RobotConfig

POLL_S = 0.005
HISTORY_LEN = 4096


@dataclass
class MotorFaults:
    """Injected faults of one motor: replies to drop (counts down), mute for good, or a status code
    (a fault of its model) in every reply."""

    drop_replies: int = 0
    mute: bool = False
    status: int | None = None


class EmulatedMitMotor:
    """One MIT-mode motor: mode, last command, timeout, and its joint in a plant (or ideal tracking)."""

    def __init__(self, motor: MotorMap, timeout_ms: float, plant: MujocoPlant | None = None):
        self.map = motor
        self.timeout_s = timeout_ms / 1000.0
        self.plant = plant
        self.enabled = False
        self.limp = True
        self.command: MitCommand | None = None
        self.commands_received: deque[MitCommand] = deque(maxlen=HISTORY_LEN)
        self.last_command_s = 0.0
        self.zero_rad = 0.0
        self.faults = MotorFaults()

    def handle(self, data: bytes, now_s: float) -> None:
        """Apply one received frame."""
        if data == ENTER_MOTOR_MODE:
            self.enabled = True
        elif data == EXIT_MOTOR_MODE:
            self.enabled = False
            self._go_limp()
        elif data == SET_ZERO:
            self.zero_rad = self._raw_state()[0]
        elif len(data) == 8:
            command = decode_command(data, self.map.ranges)
            self.commands_received.append(command)
            if self.enabled:
                self.command, self.limp, self.last_command_s = command, False, now_s
                self._drive()

    def check_timeout(self, now_s: float) -> None:
        """Go limp when in motor mode without a command for longer than the timeout."""
        if self.enabled and not self.limp and now_s - self.last_command_s > self.timeout_s:
            self._go_limp()

    def reply(self) -> bytes:
        """The reply bytes of the motor's model: id, position, velocity, torque in the motor frame, status."""
        p, v, t = self._raw_state()
        fmt = self.map.profile.reply
        status = self.faults.status
        if status is None:
            status = int(self.enabled) if fmt.status is StatusField.ID_HIGH_NIBBLE else 0
        return encode_reply(MitReply(self.map.id, p - self.zero_rad, v, t, status), fmt, self.map.ranges)

    def _raw_state(self) -> tuple[float, float, float]:
        m = self.map
        if self.plant is None:
            p = self.command.p_rad if self.command is not None and not self.limp else 0.0
            return p + self.zero_rad, 0.0, 0.0
        q, qd = self.plant.state(m.joint_index)
        scale = m.direction * m.reduction
        return m.motor_rad(q), scale * qd, self.plant.torque_nm(m.joint_index) / scale

    def _drive(self) -> None:
        if self.plant is None:
            return
        c, m = self.command, self.map
        target = m.joint_rad(c.p_rad + self.zero_rad)
        r2 = m.reduction**2
        self.plant.command(m.joint_index, target, r2 * c.kp, r2 * c.kd, m.joint_nm(c.t_nm + c.kd * c.v_rad_s))

    def _go_limp(self) -> None:
        self.limp = True
        self.command = None
        if self.plant is not None:
            self.plant.command(self.map.joint_index, 0.0, 0.0, 0.0)


class MitMotorBus:
    """The motors of one CAN bus answering on a virtual python-can channel (in a daemon thread)."""

    def __init__(self, channel: str, motors: list[EmulatedMitMotor], clock: Callable[[], float] = time.monotonic):
        """`clock`: the motors' time for their command timeout (a plant's simulation clock in emulated runs)."""
        self.channel = channel
        self.clock = clock
        self.motors = {m.map.id: m for m in motors}
        self._error_frames_to_send = 0
        self._bus = can.Bus(interface="virtual", channel=channel)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name=f"mit-motors-{channel}", daemon=True)

    def start(self) -> MitMotorBus:
        """Start answering."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop answering and release the channel."""
        self._stop.set()
        self._thread.join()
        self._bus.shutdown()

    def __enter__(self) -> MitMotorBus:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def send_error_frames(self, count: int) -> None:
        """Put `count` error frames on the bus, one per received frame (a failing bus)."""
        self._error_frames_to_send += count

    def _serve(self) -> None:
        next_check_s = 0.0
        while not self._stop.is_set():
            msg = self._bus.recv(timeout=POLL_S)
            now_s = self.clock()
            if now_s >= next_check_s:
                for motor in self.motors.values():
                    motor.check_timeout(now_s)
                next_check_s = now_s + POLL_S
            if (msg is None or msg.is_error_frame or msg.is_extended_id or msg.is_remote_frame
                    or msg.arbitration_id not in self.motors):
                continue
            if self._error_frames_to_send > 0:
                self._error_frames_to_send -= 1
                self._bus.send(can.Message(is_error_frame=True, arbitration_id=0, data=b""))
                continue
            motor = self.motors[msg.arbitration_id]
            motor.handle(bytes(msg.data), now_s)
            if motor.faults.mute:
                continue
            if motor.faults.drop_replies > 0:
                motor.faults.drop_replies -= 1
                continue
            self._bus.send(can.Message(arbitration_id=motor.map.reply_arbitration_id, data=motor.reply(), is_extended_id=False))


def robot_motor_buses(robot: RobotConfig, plant: MujocoPlant | None = None,
                      channels: dict[str, str] | None = None,
                      clock: Callable[[], float] = time.monotonic) -> dict[str, MitMotorBus]:
    """One (unstarted) emulated motor bus per CAN bus of `robot` (channel overrides by bus name), the
    motor timeout timed by `clock`."""
    channels = channels or {}
    out = {}
    for bus in can_buses(robot):
        s = bus.settings
        motors = [EmulatedMitMotor(m, s.motor_timeout_ms, plant) for m in bus.motors]
        out[s.name] = MitMotorBus(channels.get(s.name, s.channel), motors, clock)
    return out
