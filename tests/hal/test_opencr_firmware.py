"""The emulated OpenCR's IMU chip and firmware (hal/emulators/opencr_firmware.py) on synthetic true
motion: its registers' noise against the configured densities (tolerances from the sample count
and the low-pass's correlation), its bias and scale draws against the datasheet tolerances, the
power-up gyro calibration and deadband, and the Madgwick filter converging from a level start."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from insactor.hal.emulators.opencr_firmware import GYRO_DEADBAND_LSB, OpenCrFirmware, OpenCrImuModel
from insactor.hal.imu.euler import quat_from_rpy
from insactor.hal.imu.opencr import (ACC_LSB_PER_G, BOARD_AXES, GYRO_LSB_PER_DEG_S, SENSOR_BLOCK_BYTES, STANDARD_GRAVITY_M_S2,
                                     pack_sensor_block)
from insactor.sim.rotations import quat_conj, rotate

GRAVITY_M_S2 = 9.81  # MuJoCo's
SAMPLES = 4000
SIGMAS = 4.0
ACC_LSB_PER_M_S2 = ACC_LSB_PER_G / STANDARD_GRAVITY_M_S2
GYRO_LSB_PER_RAD_S = math.degrees(1.0) * GYRO_LSB_PER_DEG_S


def _still(model: OpenCrImuModel, quat_wxyz=(1.0, 0.0, 0.0, 0.0), samples: int = SAMPLES):
    """A board powered up still in `quat_wxyz`, then sampled `samples` times there: the firmware,
    the registers of each sample (gyro, acc, angles: samples x 3 each) and the chip's raw gyro."""
    firmware = OpenCrFirmware(model)
    accel = rotate(quat_conj(np.asarray(quat_wxyz)), np.array([0.0, 0.0, GRAVITY_M_S2]))
    firmware.power_up(accel)
    gyro, acc, angles, raw_gyro = [], [], [], []
    for _ in range(samples):
        r = firmware.sample(np.zeros(3), accel)
        gyro.append(r.gyro_lsb)
        acc.append(r.acc_lsb)
        angles.append(r.angles)
        raw_gyro.append(firmware.raw_gyro_lsb)
    return firmware, np.array(gyro), np.array(acc), np.array(angles), np.array(raw_gyro)


def _noise_tolerances(model: OpenCrImuModel, samples: int) -> tuple[float, float, float]:
    """SIGMAS standard errors, for `samples` of the chip's AR(1) noise (pole a), of the sample
    standard deviation (relative), of the mean (in sigmas) and of the lag-1 autocorrelation."""
    a = model.pole
    std_rel = math.sqrt((1 + a * a) / (2 * samples * (1 - a * a)))
    mean = math.sqrt((1 + a) / ((1 - a) * samples))
    lag1 = math.sqrt((1 - a * a) / samples)
    return SIGMAS * std_rel, SIGMAS * mean, SIGMAS * lag1


def test_the_accelerometer_registers_carry_the_configured_noise_density_through_the_41_hz_low_pass():
    model = OpenCrImuModel()
    firmware, _, acc, _, _ = _still(model)
    sigma_lsb = math.hypot(model.noise_sigma(model.accel_noise_density_m_s2_per_sqrt_hz) * ACC_LSB_PER_M_S2, math.sqrt(1 / 12))
    std_tol, mean_tol, lag1_tol = _noise_tolerances(model, SAMPLES)
    chip = firmware.chip
    expected_mean = (chip.scale[3:] * BOARD_AXES * np.array([0.0, 0.0, GRAVITY_M_S2]) + chip.bias[3:]) * ACC_LSB_PER_M_S2
    centred = acc - acc.mean(axis=0)
    lag1 = (centred[1:] * centred[:-1]).mean(axis=0) / centred.var(axis=0)
    assert sigma_lsb == pytest.approx(39.4, abs=0.1)  # 300 ug/sqrt(Hz) x sqrt(pi/2 x 41 Hz) x 16384 LSB/g
    np.testing.assert_allclose(acc.std(axis=0), sigma_lsb, rtol=std_tol)
    np.testing.assert_allclose(acc.mean(axis=0), expected_mean, atol=mean_tol * sigma_lsb)
    np.testing.assert_allclose(lag1, model.pole, atol=lag1_tol)


def test_the_chips_raw_gyro_carries_its_noise_density_and_its_bias():
    model = OpenCrImuModel()
    firmware, _, _, _, raw_gyro = _still(model)
    sigma_lsb = math.hypot(model.noise_sigma(model.gyro_noise_density_rad_s_per_sqrt_hz) * GYRO_LSB_PER_RAD_S, math.sqrt(1 / 12))
    std_tol, mean_tol, _ = _noise_tolerances(model, SAMPLES)
    assert model.noise_sigma(model.gyro_noise_density_rad_s_per_sqrt_hz) * GYRO_LSB_PER_RAD_S == pytest.approx(1.32, abs=0.01)
    np.testing.assert_allclose(raw_gyro.std(axis=0), sigma_lsb, rtol=std_tol)
    np.testing.assert_allclose(raw_gyro.mean(axis=0), firmware.chip.bias[:3] * GYRO_LSB_PER_RAD_S, atol=mean_tol * sigma_lsb)


def test_bias_and_scale_errors_are_drawn_per_board_with_a_third_of_the_datasheet_tolerance_as_sigma():
    model = OpenCrImuModel()
    boards = 600
    chips = [OpenCrFirmware(dataclasses.replace(model, seed=seed)).chip for seed in range(boards)]
    bias = np.array([c.bias for c in chips])
    scale = np.array([c.scale for c in chips])
    tolerance = np.array([*model.gyro_bias_tolerance_rad_s, *model.accel_bias_tolerance_m_s2])
    relative = SIGMAS / math.sqrt(2 * boards)
    np.testing.assert_allclose(bias.std(axis=0), tolerance / 3, rtol=relative)
    np.testing.assert_allclose(scale.std(axis=0), np.repeat([model.gyro_scale_tolerance_fraction,
                                                             model.accel_scale_tolerance_fraction], 3) / 3, rtol=relative)


def test_the_power_up_calibration_takes_the_gyro_bias_out_and_the_deadband_reads_rest_as_0():
    firmware, gyro, _, angles, _ = _still(OpenCrImuModel())
    bias_lsb = firmware.chip.bias[:3] * GYRO_LSB_PER_RAD_S
    assert np.abs(bias_lsb).max() > 5 * GYRO_DEADBAND_LSB  # there is a bias to take out
    assert np.all(np.abs(firmware.gyro_zero_lsb - (bias_lsb - 0.5)) < 0.85)  # floor(mean of 512 samples)
    assert np.all((gyro == 0) | (np.abs(gyro) > GYRO_DEADBAND_LSB))
    assert (gyro == 0).mean() > 0.99
    assert np.abs(angles[:, 2]).max() <= 1  # at rest the yaw holds (0.1 deg units)


def test_a_turn_reads_the_rate_in_16_4_lsb_per_deg_s_in_the_boards_axes_with_its_scale_error():
    firmware = OpenCrFirmware(OpenCrImuModel())
    level = np.array([0.0, 0.0, GRAVITY_M_S2])
    firmware.power_up(level)
    rate_rad_s = np.array([0.5, -1.0, 2.0])
    gyro = np.array([firmware.sample(rate_rad_s, level).gyro_lsb for _ in range(400)])
    chip = firmware.chip
    expected = chip.scale[:3] * BOARD_AXES * rate_rad_s * GYRO_LSB_PER_RAD_S + chip.bias[:3] * GYRO_LSB_PER_RAD_S - firmware.gyro_zero_lsb
    np.testing.assert_allclose(gyro[10:].mean(axis=0), expected, atol=1.0)  # the mean of 3 truncates toward 0


def test_the_filter_started_level_converges_on_a_tilted_board_at_madgwicks_rate():
    model = OpenCrImuModel(filter_warmup_s=0.0)
    body_roll_rad, body_pitch_rad = 0.3, -0.2
    quat = quat_from_rpy(body_roll_rad, body_pitch_rad, 0.0)
    _, _, acc, angles, _ = _still(model, quat, samples=round(5.0 * model.sample_hz))
    board_rad = angles[:, :2] * math.radians(0.1)
    ax, ay, az = acc.mean(axis=0)
    accelerometer_rad = np.array([math.atan2(ay, az), math.atan2(-ax, math.hypot(ay, az))])  # what the filter converges on
    error = np.abs(board_rad - accelerometer_rad).max(axis=1)
    assert accelerometer_rad == pytest.approx([-body_roll_rad, -body_pitch_rad], abs=0.07)  # board = body turned about z
    at_s = lambda t: error[round(t * model.sample_hz) - 1]  # noqa: E731
    assert at_s(0.5) > 0.15  # gradient steps of beta: about 2 beta = 0.2 rad/s
    assert at_s(5.0) < math.radians(0.5)


def test_the_same_seed_gives_the_same_board_and_another_seed_another():
    def registers(seed: int) -> np.ndarray:
        return _still(OpenCrImuModel(seed=seed, filter_warmup_s=0.0), samples=50)[2]
    assert np.array_equal(registers(3), registers(3))
    assert not np.array_equal(registers(3), registers(4))


def test_a_restarted_board_reads_the_new_motion_at_once_and_stays_the_same_board():
    model = OpenCrImuModel(seed=3)
    firmware, *_ = _still(model, samples=10)
    zero, bias, scale = firmware.gyro_zero_lsb.copy(), firmware.chip.bias.copy(), firmware.chip.scale.copy()
    quat = quat_from_rpy(0.2, -0.1, 2.5)
    gyro = np.array([0.5, -0.3, 1.0])
    accel = rotate(quat_conj(quat), np.array([0.0, 0.0, GRAVITY_M_S2]))
    registers = firmware.restart(gyro, accel, quat)
    roll, pitch, yaw = np.radians(np.array(registers.angles) * 0.1)
    np.testing.assert_allclose((-roll, -pitch, yaw), (0.2, -0.1, 2.5), atol=math.radians(0.1))  # the board's axes: x, y turned
    read_gyro = BOARD_AXES * np.array(registers.gyro_lsb) / GYRO_LSB_PER_RAD_S
    np.testing.assert_allclose(read_gyro, gyro, rtol=0.03, atol=0.01)  # scale 1 %, what the calibration left of the bias
    np.testing.assert_array_equal(firmware.gyro_zero_lsb, zero)
    np.testing.assert_array_equal(firmware.chip.bias, bias)
    np.testing.assert_array_equal(firmware.chip.scale, scale)
    with pytest.raises(RuntimeError, match="before power_up"):
        OpenCrFirmware(model).restart(gyro, accel, quat)


def test_a_saturated_gyro_less_its_zero_offset_wraps_around_as_the_firmwares_int16_does():
    firmware = OpenCrFirmware(OpenCrImuModel())
    level = np.array([0.0, 0.0, GRAVITY_M_S2])
    firmware.power_up(level)
    firmware.gyro_zero_lsb = np.array([40, 0, 0])
    beyond_full_scale = np.array([-40.0 * BOARD_AXES[0], 0.0, 0.0])  # 2,290 deg/s on the board's x, past its 2,000
    registers = [firmware.sample(beyond_full_scale, level) for _ in range(50)][-1]
    assert firmware.raw_gyro_lsb[0] == -32768
    assert registers.gyro_lsb[0] == -32768 - 40 + 65536
    assert len(pack_sensor_block(0, 11.1, registers.gyro_lsb, registers.acc_lsb, registers.angles)) == SENSOR_BLOCK_BYTES


def test_every_register_fits_its_int16_through_violent_motion_and_restarts():
    rng = np.random.default_rng(0)
    firmware = OpenCrFirmware(OpenCrImuModel(seed=3))
    firmware.power_up(np.array([0.0, 0.0, GRAVITY_M_S2]))
    blocks = []
    for k in range(2000):
        gyro_rad_s, accel_m_s2 = rng.normal(0.0, 60.0, 3), rng.normal(0.0, 60.0, 3)  # past both full scales
        r = firmware.restart(gyro_rad_s, accel_m_s2, np.array([1.0, 0.0, 0.0, 0.0])) if k % 50 == 0 else firmware.sample(gyro_rad_s, accel_m_s2)
        blocks.append(pack_sensor_block(0, 11.1, r.gyro_lsb, r.acc_lsb, r.angles))
    assert {len(b) for b in blocks} == {SENSOR_BLOCK_BYTES}
