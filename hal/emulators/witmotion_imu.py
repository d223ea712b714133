"""An emulated WitMotion IMU on a pty: what `hal.imu.witmotion.WitMotionImu` reads on a real robot.

Like the device, it streams: once started, a thread writes the source's reading (the MuJoCo IMU
sensors, turned into the sensor's mounting) as angular velocity and quaternion packets every
`period_s`. Whoever steps the plant also calls `publish()` after each step, so the newest packets
always describe the newest state, also when the physics runs faster than real time; the thread
then only fills the gaps (the state it sends there is the same one).

Acceleration samples follow the device's own clock, which here is the simulation's:
when a publish finds the physics advanced by `n` periods, it writes `n` packet sets whose
acceleration is the mean specific force over that time (from the change of the source's velocity
integral, gravity added back), as the device's internal filter averages between outputs. A driver
that integrates the packets at the output rate then gets the velocity change the physics made.
The gap-filling thread writes no acceleration when the physics has not moved. A full pty drops
packets as a real device overruns, instead of blocking the physics. `publish()` returns once the
bytes are readable on the port's side (the pty hands them over asynchronously), so a read after
a step sees that step. `corrupt_next()` flips a byte of the next packet set, for tests.
"""

from __future__ import annotations

import fcntl
import os
import struct
import termios
import threading
import time
from typing import Callable

import numpy as np

from insactor.hal.imu.witmotion import encode_reading
from insactor.hal.emulators.plant import MujocoPlant
from insactor.hal.emulators.pty_device import PtyDevice
from insactor.hal.interface import ImuReading
from insactor.sim.rotations import quat_conj, quat_mul, rotate


HANDOVER_TIMEOUT_S = 0.05


def _readable_bytes(fd: int) -> int:
    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]


class WitMotionEmulator(PtyDevice):
    """A WitMotion IMU mounted `mount_quat_wxyz` (body to sensor) on the plant's IMU body, sampling
    every `period_s` of simulated time."""

    def __init__(self, plant: MujocoPlant, mount_quat_wxyz: np.ndarray = np.array([1.0, 0.0, 0.0, 0.0]), period_s: float = 0.005):
        self.source = plant
        self.clock: Callable[[], float] = plant.time_s
        self.gravity_m_s2 = float(-plant.world.model.opt.gravity[2])
        self.period_s = period_s
        self.mount = np.asarray(mount_quat_wxyz, dtype=float)
        super().__init__("witmotion-imu")
        os.set_blocking(self._master, False)
        self.published = 0
        self.dropped = 0
        self._corrupt = False
        self._last_s = -np.inf
        self._sample_clock_s: float | None = None
        self._sample_integral_m_s = np.zeros(3)
        self._lock = threading.Lock()

    def publish(self) -> None:
        """Write one packet set of the source's current reading."""
        with self._lock:
            self._publish()

    def _mean_specific_force(self, body: ImuReading) -> tuple[int, np.ndarray]:
        """How many sample periods the physics advanced since the last acceleration sample, and the
        mean specific force over them in the body frame (the sensor reading on the first call)."""
        now_s = self.clock()
        if self._sample_clock_s is None:
            self._sample_clock_s, self._sample_integral_m_s = now_s, body.velocity_integral_m_s.copy()
            return 1, np.asarray(body.accel_m_s2, dtype=float)
        periods = int(round((now_s - self._sample_clock_s) / self.period_s))
        if periods == 0:
            return 0, np.zeros(3)
        mean_accel = (body.velocity_integral_m_s - self._sample_integral_m_s) / (periods * self.period_s)
        self._sample_clock_s += periods * self.period_s
        self._sample_integral_m_s = body.velocity_integral_m_s.copy()
        world = mean_accel + np.array([0.0, 0.0, self.gravity_m_s2])
        return periods, rotate(quat_conj(body.quat_wxyz), world)

    def _publish(self) -> None:
        self._last_s = time.monotonic()
        body = self.source.read_imu()
        periods, accel = self._mean_specific_force(body)
        inverse = quat_conj(self.mount)
        sensor = ImuReading(quat_mul(body.quat_wxyz, self.mount), rotate(inverse, body.gyro_rad_s), rotate(inverse, accel), body.stamp_s)
        data = bytearray(encode_reading(sensor) * periods if periods else encode_reading(sensor, with_accel=False))
        if self._corrupt:
            data[5] ^= 0xFF
            self._corrupt = False
        before = _readable_bytes(self._slave)
        try:
            os.write(self._master, bytes(data))
        except BlockingIOError:
            self.dropped += 1
            return
        self.published += 1
        deadline_s = time.monotonic() + HANDOVER_TIMEOUT_S
        while _readable_bytes(self._slave) < before + len(data) and time.monotonic() < deadline_s:
            time.sleep(0)

    def corrupt_next(self) -> None:
        """Flip a data byte of the next packet set (its checksum then fails)."""
        self._corrupt = True

    def _serve(self) -> None:
        """Stream a packet set every `period_s` of wall time when the plant has not published one."""
        while not self._stop.is_set():
            with self._lock:
                if time.monotonic() - self._last_s >= self.period_s:
                    self._publish()
            self._stop.wait(self.period_s / 2)
