"""The OP3's OpenCR IMU as the board measures it: the chip's noise, bias, scale error, low-pass and
int16 output, and the ROBOTIS firmware that turns those samples into the OpenCR's gyro,
accelerometer and roll/pitch/yaw registers. `opencr.py` runs it on the plant's simulation clock.

The chip (defaults; InvenSense MPU-9250 Product Specification PS-MPU-9250A-01 rev 1.0, tables 1
and 2: the IMU of the OpenCR 1.0 the OP3 shipped with; boards since 2020 carry an ICM-20648):
gyro rate noise density 0.01 deg/s/sqrt(Hz), initial zero-rate output tolerance +-5 deg/s, scale
factor tolerance +-3 %; accelerometer noise density 300 ug/sqrt(Hz), zero-g tolerance +-60 mg
(x, y) and +-80 mg (z), scale tolerance +-3 %. Bias and scale error are drawn once per board from
a normal with sigma a third of the tolerance (a stated choice: the datasheet gives bounds, no
distribution). The chip's digital low-pass (41 Hz for both, as the firmware sets it) is taken as
a first-order low-pass sampled at the firmware's rate: the signal passes y_k = a y_k-1 + (1 - a)
x_k with a = exp(-2 pi f_c / f_s), and the white noise comes out as the same filter's sampled
output, an AR(1) sequence of variance density^2 pi f_c / 2. Samples are rounded to int16 at
+-2000 deg/s (16.4 LSB per deg/s) and +-2 g (16384 LSB per g), in the board's axes.

The firmware (ROBOTIS-GIT/OpenCR @ 68ec75d8, arduino/opencr_arduino/opencr/libraries: IMU/IMU.cpp,
IMU/MPU9250.cpp, IMU/MadgwickAHRS.cpp, OP3/examples/opencr_op3/dxl_hw_op3.cpp and dxl_node_op3.cpp):
- it samples at 200 Hz (`cIMU::begin`'s default, which the OP3 firmware takes);
- at power-up the gyro's zero is the sum of 512 samples shifted right by 9 (the board is still),
  subtracted from every later sample; the accelerometer is not calibrated (only on command);
- each gyro output is the mean of the last 3 samples (C integer division), and |mean| <= 3 LSB
  reads 0;
- orientation: Madgwick's IMU update (beta 0.1, the library's default) on that gyro (scaled by
  the firmware's 2000/32768 deg/s per LSB) and the raw accelerometer, once per sample, starting
  from the identity (level, heading 0) when the calibration ends. Exact float arithmetic here
  where the firmware has float32 and the fast inverse square root;
- registers: gyro = the averaged gyro, acc = the chip's raw accelerometer, roll/pitch/yaw = the
  filter's Z-Y-X angles in 0.1 deg, truncated (the roll/pitch offset registers are not applied).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from insactor.hal.imu.euler import quat_from_rpy, rpy_from_quat
from insactor.hal.imu.opencr import ACC_LSB_PER_G, BOARD_AXES, GYRO_LSB_PER_DEG_S, INT16_MAX, INT16_MIN, angle_register
from insactor.hal.imu.witmotion import STANDARD_GRAVITY_M_S2
from insactor.hal.interface import ImuReading
from insactor.sim.rotations import quat_conj, rotate

CALIBRATION_SAMPLES = 512
GYRO_AVERAGE_SAMPLES = 3
GYRO_DEADBAND_LSB = 3
FILTER_GYRO_DEG_S_PER_LSB = 2000.0 / 32768.0
"""The firmware's `gRes`: what its filter takes one gyro LSB for (the chip's is 1/16.4 deg/s)."""
SAMPLE_TIME_TOLERANCE_S = 1e-9


@dataclass(frozen=True)
class OpenCrImuModel:
    """The emulated OpenCR's IMU chip and firmware (defaults: the OP3's, see the module docstring).
    `filter_warmup_s`: how long the orientation filter ran with the board still in the start pose
    before the emulation's first sample (after the power-up calibration); 0 starts it level."""

    sample_hz: float = 200.0
    chip_bandwidth_hz: float = 41.0
    gyro_noise_density_rad_s_per_sqrt_hz: float = math.radians(0.01)
    accel_noise_density_m_s2_per_sqrt_hz: float = 300e-6 * STANDARD_GRAVITY_M_S2
    gyro_bias_tolerance_rad_s: tuple[float, float, float] = (math.radians(5.0),) * 3
    accel_bias_tolerance_m_s2: tuple[float, float, float] = (0.060 * STANDARD_GRAVITY_M_S2, 0.060 * STANDARD_GRAVITY_M_S2,
                                                             0.080 * STANDARD_GRAVITY_M_S2)
    gyro_scale_tolerance_fraction: float = 0.03
    accel_scale_tolerance_fraction: float = 0.03
    madgwick_beta: float = 0.1
    filter_warmup_s: float = 10.0
    seed: int | tuple[int, ...] = 0
    """The board's draw (bias, scale, noise): any seed numpy's default_rng takes."""

    @property
    def pole(self) -> float:
        """The chip low-pass's coefficient a per sample."""
        return math.exp(-2.0 * math.pi * self.chip_bandwidth_hz / self.sample_hz)

    def noise_sigma(self, density: float) -> float:
        """Standard deviation of one sample of white noise of `density` (per sqrt(Hz)) through the low-pass."""
        return density * math.sqrt(math.pi * self.chip_bandwidth_hz / 2.0)


@dataclass(frozen=True)
class OpenCrRegisters:
    """One sample's sensor registers: gyro and acc (int16 LSB, board axes), roll/pitch/yaw (0.1 deg)."""

    gyro_lsb: tuple[int, int, int]
    acc_lsb: tuple[int, int, int]
    angles: tuple[int, int, int]


class _Chip:
    """The chip's six axes (gyro x y z, accelerometer x y z): scale, bias, low-pass, noise and
    int16 output in LSB."""

    def __init__(self, model: OpenCrImuModel):
        self._rng = np.random.default_rng(model.seed)
        gyro_lsb_per_rad_s = math.degrees(1.0) * GYRO_LSB_PER_DEG_S
        self.lsb_per_unit = np.repeat([gyro_lsb_per_rad_s, ACC_LSB_PER_G / STANDARD_GRAVITY_M_S2], 3)
        self.pole = model.pole
        self.sigma = np.repeat([model.noise_sigma(model.gyro_noise_density_rad_s_per_sqrt_hz),
                                model.noise_sigma(model.accel_noise_density_m_s2_per_sqrt_hz)], 3)
        self.bias = self._rng.normal(0.0, np.array([*model.gyro_bias_tolerance_rad_s, *model.accel_bias_tolerance_m_s2]) / 3.0)
        self.scale = 1.0 + self._rng.normal(0.0, np.repeat([model.gyro_scale_tolerance_fraction,
                                                            model.accel_scale_tolerance_fraction], 3) / 3.0)
        self.noise = self._rng.normal(0.0, self.sigma)
        self.signal: np.ndarray | None = None

    def sample(self, board_value: np.ndarray) -> np.ndarray:
        """The int16 outputs (LSB) for the true gyro (rad/s) and specific force (m/s^2) in the board's axes."""
        a = self.pole
        self.signal = board_value.copy() if self.signal is None else a * self.signal + (1.0 - a) * board_value
        self.noise = a * self.noise + math.sqrt(1.0 - a * a) * self.sigma * self._rng.standard_normal(6)
        out = (self.scale * self.signal + self.bias + self.noise) * self.lsb_per_unit
        return np.minimum(np.maximum(np.rint(out), INT16_MIN), INT16_MAX).astype(int)


class Madgwick:
    """Madgwick's IMU update (gyro and accelerometer, no magnetometer) of the board's orientation
    quaternion (w, x, y, z), board to world, z up."""

    def __init__(self, beta: float):
        self.beta = beta
        self.q = [1.0, 0.0, 0.0, 0.0]

    def update(self, gx: float, gy: float, gz: float, ax: float, ay: float, az: float, dt_s: float) -> None:
        """One step on the gyro (rad/s) and accelerometer (any unit) over `dt_s`."""
        q0, q1, q2, q3 = self.q
        dq0 = 0.5 * (-q1 * gx - q2 * gy - q3 * gz)
        dq1 = 0.5 * (q0 * gx + q2 * gz - q3 * gy)
        dq2 = 0.5 * (q0 * gy - q1 * gz + q3 * gx)
        dq3 = 0.5 * (q0 * gz + q1 * gy - q2 * gx)
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        if norm > 0.0:
            ax, ay, az = ax / norm, ay / norm, az / norm
            s0 = 4 * q0 * q2 * q2 + 2 * q2 * ax + 4 * q0 * q1 * q1 - 2 * q1 * ay
            s1 = (4 * q1 * q3 * q3 - 2 * q3 * ax + 4 * q0 * q0 * q1 - 2 * q0 * ay - 4 * q1 + 8 * q1 * q1 * q1
                  + 8 * q1 * q2 * q2 + 4 * q1 * az)
            s2 = (4 * q0 * q0 * q2 + 2 * q0 * ax + 4 * q2 * q3 * q3 - 2 * q3 * ay - 4 * q2 + 8 * q2 * q1 * q1
                  + 8 * q2 * q2 * q2 + 4 * q2 * az)
            s3 = 4 * q1 * q1 * q3 - 2 * q1 * ax + 4 * q2 * q2 * q3 - 2 * q2 * ay
            step = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2 + s3 * s3)
            if step > 0.0:
                b = self.beta / step
                dq0, dq1, dq2, dq3 = dq0 - b * s0, dq1 - b * s1, dq2 - b * s2, dq3 - b * s3
        q0, q1, q2, q3 = q0 + dq0 * dt_s, q1 + dq1 * dt_s, q2 + dq2 * dt_s, q3 + dq3 * dt_s
        norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
        self.q = [q0 / norm, q1 / norm, q2 / norm, q3 / norm]


class OpenCrFirmware:
    """The chip and firmware of one board (seeded by the model): `power_up(...)` once, with the
    board still, then `sample(...)` at every sample instant (1 / `model.sample_hz` apart)."""

    def __init__(self, model: OpenCrImuModel):
        self.model = model
        self.chip = _Chip(model)
        self.filter = Madgwick(model.madgwick_beta)
        self.gyro_zero_lsb = np.zeros(3, dtype=int)
        self.raw_gyro_lsb = np.zeros(3, dtype=int)
        self._calibration_left = CALIBRATION_SAMPLES
        self._calibration_sum = np.zeros(3, dtype=int)
        self._gyro_history: list[np.ndarray] = [np.zeros(3, dtype=int)] * GYRO_AVERAGE_SAMPLES

    def power_up(self, still_accel_m_s2: np.ndarray) -> OpenCrRegisters:
        """The board switched on and left still, reading `still_accel_m_s2` (body frame, gravity
        alone): the gyro calibration, then `model.filter_warmup_s` of the filter; the last registers."""
        samples = self._calibration_left + round(self.model.filter_warmup_s * self.model.sample_hz)
        registers = [self.sample(np.zeros(3), still_accel_m_s2) for _ in range(samples)]
        return registers[-1]

    def restart(self, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray, quat_wxyz: np.ndarray) -> OpenCrRegisters:
        """The same board (bias, scale, gyro zero, noise) put into another motion at once, as a
        simulator's reset puts the robot: the chip's low-pass and the gyro average start on this
        motion as if it had lasted, and the filter on the body's orientation `quat_wxyz` (body to
        world), its yaw register reading the body's heading. The registers of one sample taken there."""
        if self._calibration_left:
            raise RuntimeError("OpenCrFirmware.restart() before power_up(): the gyro is not calibrated")
        self.chip.signal = None
        raw_gyro, raw_acc = self._chip_sample(gyro_rad_s, accel_m_s2)
        self._gyro_history = [wrap_int16(raw_gyro - self.gyro_zero_lsb)] * GYRO_AVERAGE_SAMPLES
        roll, pitch, heading = rpy_from_quat(np.asarray(quat_wxyz))
        self.filter.q = [float(v) for v in quat_from_rpy(-roll, -pitch, heading)]  # the board's axes, yaw free (no magnetometer)
        return self._registers(self._averaged_gyro(), raw_acc)

    def _chip_sample(self, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The chip's raw gyro and accelerometer LSB (board axes) for the body-frame truth."""
        raw = self.chip.sample(np.concatenate([BOARD_AXES * np.asarray(gyro_rad_s), BOARD_AXES * np.asarray(accel_m_s2)]))
        self.raw_gyro_lsb = raw[:3]
        return raw[:3], raw[3:]

    def _averaged_gyro(self) -> np.ndarray:
        """The mean of the gyro history (C integer division) with the deadband applied."""
        total = sum(self._gyro_history)
        gyro = np.sign(total) * (np.abs(total) // GYRO_AVERAGE_SAMPLES)  # C division truncates toward zero
        gyro[np.abs(gyro) <= GYRO_DEADBAND_LSB] = 0
        return gyro

    def _registers(self, gyro: np.ndarray, raw_acc: np.ndarray) -> OpenCrRegisters:
        roll, pitch, yaw = rpy_from_quat(np.asarray(self.filter.q))
        return OpenCrRegisters(tuple(int(v) for v in gyro), tuple(int(v) for v in raw_acc),
                               (angle_register(roll), angle_register(pitch), angle_register(yaw)))

    def sample(self, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray) -> OpenCrRegisters:
        """One firmware cycle on the true body-frame angular velocity and specific force."""
        raw_gyro, raw_acc = self._chip_sample(gyro_rad_s, accel_m_s2)
        self.raw_gyro_lsb = raw_gyro
        calibrating = self._calibration_left > 0
        if calibrating:
            self._calibration_sum += raw_gyro
            self._calibration_left -= 1
            self.gyro_zero_lsb = self._calibration_sum // CALIBRATION_SAMPLES  # the firmware's sum >> 9: a floor
            zeroed = raw_gyro
        else:
            zeroed = wrap_int16(raw_gyro - self.gyro_zero_lsb)
        self._gyro_history = [zeroed, *self._gyro_history[:-1]]
        gyro = self._averaged_gyro()
        if not calibrating:
            gx, gy, gz = (math.radians(float(v) * FILTER_GYRO_DEG_S_PER_LSB) for v in gyro)
            self.filter.update(gx, gy, gz, *(float(v) for v in raw_acc), 1.0 / self.model.sample_hz)
        return self._registers(gyro, raw_acc)


def wrap_int16(values: np.ndarray) -> np.ndarray:
    """Values stored into the firmware's int16_t variables: a saturated raw sample minus its zero
    offset wraps around, as the C conversion does on the board."""
    return (values - INT16_MIN) % (INT16_MAX - INT16_MIN + 1) + INT16_MIN


def still_accel_m_s2(quat_wxyz: np.ndarray, gravity_m_s2: float) -> np.ndarray:
    """The specific force (body frame) a board at rest in orientation `quat_wxyz` reads under gravity."""
    return rotate(quat_conj(quat_wxyz), np.array([0.0, 0.0, gravity_m_s2]))


class ClockedFirmware:
    """A board's firmware on a simulation clock: powered up still in the start pose, then sampled
    before the physics substep at or after each sample instant (`substep`, on MuJoCo's step grid:
    up to one physics step late); `registers` are the newest sample's."""

    def __init__(self, model: OpenCrImuModel, still_accel_m_s2: np.ndarray, now_s: float):
        """`still_accel_m_s2`: the specific force the still board reads at power-up (body frame)."""
        self.firmware = OpenCrFirmware(model)
        self.period_s = 1.0 / model.sample_hz
        self.registers = self.firmware.power_up(still_accel_m_s2)
        self._next_sample_s = now_s + self.period_s

    def substep(self, now_s: float, imu: Callable[[], ImuReading]) -> None:
        """Before a physics substep at simulation time `now_s`: a sample of `imu()` when one is due."""
        self._next_sample_s = min(self._next_sample_s, now_s + self.period_s)  # the world was reset to an earlier time
        if now_s + SAMPLE_TIME_TOLERANCE_S >= self._next_sample_s:
            reading = imu()
            self.registers = self.firmware.sample(reading.gyro_rad_s, reading.accel_m_s2)
            self._next_sample_s += self.period_s

    def restart(self, now_s: float, reading: ImuReading) -> None:
        """The robot put into another motion at `now_s` (a simulator's reset), read as `reading`:
        `OpenCrFirmware.restart`, the next sample one period on."""
        self.registers = self.firmware.restart(reading.gyro_rad_s, reading.accel_m_s2, reading.quat_wxyz)
        self._next_sample_s = now_s + self.period_s
