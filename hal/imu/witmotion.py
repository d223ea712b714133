"""WitMotion serial IMUs (WT901 family, HWT901B, WT61 and kin): the 11-byte 0x55 packets over pyserial.

A packet is 0x55, a kind byte, four little-endian int16 values and a checksum (the low byte of the
sum of the first ten bytes). Kinds used: 0x51 acceleration (value / 32768 * 16 g), 0x52 angular
velocity (value / 32768 * 2000 deg/s), 0x59 quaternion (value / 32768, w x y z); the fourth value
of 0x51 and 0x52 is the temperature and is ignored, other kinds are skipped.

The device streams on its own (set its output rate to at least the control rate and enable the
acceleration, angular velocity and quaternion outputs). `WitMotionImu.read_imu()` drains what
has arrived without a thread, so a control tick never waits on the IMU; a reading is stamped when
its quaternion was drained, and when the stream stops the stamp ages until the safety layer's
`max_imu_age_s` faults the robot.

Every acceleration packet drained is integrated (turned into the world by its packet set's
quaternion, standard gravity removed, times one period of `output_rate_hz`) into the reading's
`velocity_integral_m_s`, so the state estimator sees the velocity change over all the device's
samples between two control ticks; set `output_rate_hz` to the rate the device is configured for.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from insactor.errors import ConfigError, UserError
from insactor.hal.imu.euler import quat_from_rpy
from insactor.hal.interface import ImuReading
from insactor.robot import TableReader
from insactor.sim.rotations import quat_conj, quat_mul, rotate

HEADER = 0x55
ACCEL, GYRO, QUAT = 0x51, 0x52, 0x59
PACKET_BYTES = 11
INT16_FULL_SCALE = 32768.0
ACCEL_FULL_SCALE_G = 16.0
GYRO_FULL_SCALE_DEG_S = 2000.0
STANDARD_GRAVITY_M_S2 = 9.80665
MAX_OUTPUT_RATE_HZ = 1000.0
_PACK = struct.Struct("<BB4hB")


def checksum(first_ten: bytes) -> int:
    """The low byte of the sum of a packet's first ten bytes."""
    return sum(first_ten) & 0xFF


def encode_packet(kind: int, values: tuple[int, int, int, int]) -> bytes:
    """One packet of `kind` with four int16 `values`."""
    body = _PACK.pack(HEADER, kind, *values, 0)[:10]
    return body + bytes([checksum(body)])


def _int16(x: np.ndarray, full_scale: float) -> tuple[int, int, int]:
    return tuple(int(v) for v in np.clip(np.round(np.asarray(x) / full_scale * INT16_FULL_SCALE), -32768, 32767))


def encode_reading(reading: ImuReading, with_accel: bool = True) -> bytes:
    """The acceleration (unless `with_accel` is False), angular velocity and quaternion packets of
    one reading (what the device sends each output period; temperature 0)."""
    gyro = _int16(np.degrees(reading.gyro_rad_s), GYRO_FULL_SCALE_DEG_S)
    q = np.clip(np.round(np.asarray(reading.quat_wxyz) * INT16_FULL_SCALE), -32768, 32767).astype(int)
    packets = encode_packet(GYRO, (*gyro, 0)) + encode_packet(QUAT, tuple(int(v) for v in q))
    if not with_accel:
        return packets
    accel = _int16(np.asarray(reading.accel_m_s2) / STANDARD_GRAVITY_M_S2, ACCEL_FULL_SCALE_G)
    return encode_packet(ACCEL, (*accel, 0)) + packets


class PacketParser:
    """Splits a byte stream into checked packets; bytes before a header and packets whose checksum
    fails are skipped and counted, so the parser resynchronises on its own."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.bad_checksums = 0
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[tuple[int, tuple[int, int, int, int]]]:
        """The complete packets in `data` (with what was left over from the last call): (kind, values)."""
        self._buffer += data
        packets = []
        while True:
            start = self._buffer.find(HEADER)
            if start < 0:
                self.skipped_bytes += len(self._buffer)
                self._buffer.clear()
                return packets
            if start:
                self.skipped_bytes += start
                del self._buffer[:start]
            if len(self._buffer) < PACKET_BYTES:
                return packets
            packet = bytes(self._buffer[:PACKET_BYTES])
            if checksum(packet[:10]) != packet[10]:
                self.bad_checksums += 1
                self.skipped_bytes += 1
                del self._buffer[:1]
                continue
            _, kind, *values, _ = _PACK.unpack(packet)
            packets.append((kind, tuple(values)))
            del self._buffer[:PACKET_BYTES]


@dataclass(frozen=True)
class WitMotionConfig:
    """The robot config's `[imu]` table: serial port, baud rate, how long `open()` waits for a first
    reading, the sensor's mounting on `robot.imu_body` (roll, pitch, yaw in degrees, body to sensor),
    and the output rate set on the device (each acceleration packet integrates over one period)."""

    port: str
    baudrate: int = 115200
    first_reading_timeout_ms: float = 500.0
    mount_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    output_rate_hz: float = 200.0

    @property
    def mount_quat_wxyz(self) -> np.ndarray:
        """The body-to-sensor rotation as a quaternion (roll about x, then pitch about y, then yaw about z)."""
        return quat_from_rpy(*np.radians(self.mount_rpy_deg))


def witmotion_config(table: Mapping[str, Any], path: str) -> WitMotionConfig:
    """Validate a robot config's `[imu]` table (driver "witmotion"); ConfigError names the field."""
    TableReader(Path(path), table, "imu.").unknown_keys(
        {"driver", "port", "baudrate", "first_reading_timeout_ms", "mount_rpy_deg", "output_rate_hz"})
    port = table.get("port")
    if not isinstance(port, str) or not port:
        raise ConfigError(path, "imu.port", f"must be a serial port path such as /dev/ttyUSB2, got {port!r}")
    baud = table.get("baudrate", WitMotionConfig.baudrate)
    if not isinstance(baud, int) or isinstance(baud, bool) or baud <= 0:
        raise ConfigError(path, "imu.baudrate", f"must be a positive integer, got {baud!r}")
    timeout = table.get("first_reading_timeout_ms", WitMotionConfig.first_reading_timeout_ms)
    if not isinstance(timeout, (int, float)) or isinstance(timeout, bool) or timeout <= 0:
        raise ConfigError(path, "imu.first_reading_timeout_ms", f"must be a positive number, got {timeout!r}")
    mount = table.get("mount_rpy_deg", [0.0, 0.0, 0.0])
    if not isinstance(mount, list) or len(mount) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in mount):
        raise ConfigError(path, "imu.mount_rpy_deg", f"must be three numbers [roll, pitch, yaw] in degrees, got {mount!r}")
    rate = table.get("output_rate_hz", WitMotionConfig.output_rate_hz)
    if not isinstance(rate, (int, float)) or isinstance(rate, bool) or not 0 < rate <= MAX_OUTPUT_RATE_HZ:
        raise ConfigError(path, "imu.output_rate_hz",
                          f"must be the device's output rate, above 0 and at most {MAX_OUTPUT_RATE_HZ:g} Hz, got {rate!r}")
    return WitMotionConfig(port, baud, float(timeout), tuple(float(v) for v in mount), float(rate))


class WitMotionImu:
    """A WitMotion IMU on a serial port, as an `ImuSource` in the body frame of `robot.imu_body`."""

    def __init__(self, config: WitMotionConfig):
        self.config = config
        self._port = None
        self.parser = PacketParser()
        self._accel_m_s2 = np.zeros(3)
        self._gyro_rad_s = np.zeros(3)
        self._quat: np.ndarray | None = None
        self._stamp_s = 0.0
        self._mount = config.mount_quat_wxyz
        self._velocity_integral_m_s = np.zeros(3)
        self._accel_pending = False

    def open(self) -> None:
        """Open the port and wait for a first quaternion; UserError naming the port when none comes."""
        import serial

        try:
            self._port = serial.Serial(self.config.port, self.config.baudrate, timeout=0)
        except (serial.SerialException, OSError) as exc:
            raise UserError(f"imu.port {self.config.port}: cannot open it ({exc})") from None
        deadline_s = time.monotonic() + self.config.first_reading_timeout_ms / 1e3
        while self._quat is None:
            self._drain()
            if self._quat is None:
                if time.monotonic() > deadline_s:
                    self.close()
                    raise UserError(
                        f"imu: no WitMotion quaternion packets on {self.config.port} within "
                        f"{self.config.first_reading_timeout_ms:g} ms (check the port, the baud rate "
                        f"{self.config.baudrate} and that the quaternion output is enabled)")
                time.sleep(0.002)

    def _drain(self) -> None:
        waiting = self._port.in_waiting
        if not waiting:
            return
        for kind, values in self.parser.feed(self._port.read(waiting)):
            if kind == ACCEL:
                self._accel_m_s2 = np.array(values[:3]) / INT16_FULL_SCALE * ACCEL_FULL_SCALE_G * STANDARD_GRAVITY_M_S2
                self._accel_pending = True
            elif kind == GYRO:
                self._gyro_rad_s = np.radians(np.array(values[:3]) / INT16_FULL_SCALE * GYRO_FULL_SCALE_DEG_S)
            elif kind == QUAT:
                q = np.array(values, dtype=float) / INT16_FULL_SCALE
                self._quat = q / np.linalg.norm(q)
                self._stamp_s = time.monotonic()
                if self._accel_pending:
                    self._integrate_accel()

    def _integrate_accel(self) -> None:
        """Add one output period of the last acceleration sample, turned into the world by its
        packet set's quaternion, gravity removed, to the running velocity integral."""
        world = rotate(self._quat, self._accel_m_s2) - np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2])
        self._velocity_integral_m_s = self._velocity_integral_m_s + world / self.config.output_rate_hz
        self._accel_pending = False

    def read_imu(self) -> ImuReading:
        """The newest reading after draining the port, turned from the sensor's frame into the body's."""
        if self._port is None or self._quat is None:
            raise RuntimeError("WitMotionImu.read_imu() before open()")
        self._drain()
        quat_body = quat_mul(self._quat, quat_conj(self._mount))
        return ImuReading(quat_body, rotate(self._mount, self._gyro_rad_s), rotate(self._mount, self._accel_m_s2), self._stamp_s,
                          velocity_integral_m_s=self._velocity_integral_m_s.copy())

    def close(self) -> None:
        """Close the port (again is fine)."""
        if self._port is not None:
            self._port.close()
            self._port = None
