"""X-series servo physics in position mode, from the register values: what the firmware's position
loop and the motor make of a goal, for the emulated servos and the MuJoCo plant alike.

The firmware's position PID (e-Manual, Position PID Gain: KP = P / 128, KI = I / 65536, KD = D / 16,
with the sampling time inside the constants) turns the position error in pulses into a PWM command
in PWM units, limited by the PWM Limit register (885 = 100 % duty). The coreless DC motor turns a
duty into output torque along its line: torque = stall_torque(V) x (duty - speed / no_load_speed(V)),
stall torque and no-load speed scaling with the supply voltage V from their 12 V ratings (the
e-Manual's 11.1 V and 14.8 V figures follow that scaling within their rounding). The current limit
caps the torque at current x the stall point's torque per ampere.

Stiffness the physics sees, at standstill in the linear range: kp = g x P / 128 x 4096 / 2 pi x
stall_torque(V) / 885 N*m/rad, and the motor line's damping stall_torque(V) / no_load_speed(V)
(0.85 N*m*s/rad at any voltage: both scale with it). `g` is the loop's output scale: ROBOTIS
documents the gains' units (KP = P / 128 ...) but not what one unit of the loop's output is in PWM,
so PWM units are assumed and `g` calibrates them where a stiffness was identified
(`LOOP_CALIBRATIONS`): for the XM430-W350, MuJoCo Menagerie's system-identified kp 21.1 N*m/rad
of the ROBOTIS OP3 at P 800, taken at the OP3's 11.1 V supply (Menagerie does not say; the OP3 runs
on a 3S LiPo), where the uncalibrated line gives 17.46 (18.88 at 12 V): g = 1.2085. The damping is
not calibrated: the datasheet's stall torque and no-load speed fix the motor line's slope, and
Menagerie's 1.084 would slow the unloaded shaft to 36 rpm at 12 V against the datasheet's 46.
A model without a calibration runs at g = 1. The I and D terms act per call (`sample_s`, the
firmware's loop period, which ROBOTIS does not publish; the ROBOTIS OP3 runs I = D = 0).
The Velocity Limit register bounds Goal and Profile Velocity, which position mode with Profile
Velocity 0 (the default) does not use, so the model does not apply it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from insactor.hal.dynamixel.control_table import (CURRENT_UNIT_A, PWM_FULL_UNITS, RATING_VOLTAGE_V, RATINGS_12V,
                                                  TICKS_PER_REV, ServoRating)

TICKS_PER_RAD = TICKS_PER_REV / (2.0 * math.pi)


@dataclass(frozen=True)
class LoopCalibration:
    """A stiffness identified on a servo model at one Position P Gain and supply voltage, and where
    it comes from: it fixes the loop's output scale `g` (module docstring)."""

    stiffness_nm_per_rad: float
    p_gain: int
    supply_v: float
    source: str


LOOP_CALIBRATIONS: dict[str, LoopCalibration] = {
    "XM430-W350": LoopCalibration(21.1, 800, 11.1, "MuJoCo Menagerie robotis_op3, system-identified position kp"),
}


@dataclass(frozen=True)
class PositionRegisters:
    """The registers the position loop reads, per servo (arrays of register values)."""

    p_gain: np.ndarray
    i_gain: np.ndarray
    d_gain: np.ndarray
    pwm_limit: np.ndarray
    current_limit: np.ndarray


class XServoModel:
    """The position loop and motor of `n` servos of one model at one supply voltage; keeps the loop's
    integral and last error between calls (one call per firmware sample)."""

    def __init__(self, model: str, supply_v: float, n: int, sample_s: float, loop_gain: float | None = None):
        """`loop_gain`: the loop's output scale g (default: the model's `LOOP_CALIBRATIONS` entry, else 1)."""
        rating: ServoRating = RATINGS_12V[model]
        self.stall_torque_nm = stall_torque_nm(rating, supply_v)
        self.no_load_speed_rad_s = rating.no_load_speed_rad_s * supply_v / RATING_VOLTAGE_V
        self.torque_per_a = rating.stall_torque_nm / rating.stall_current_a
        self.loop_gain = calibrated_loop_gain(model) if loop_gain is None else loop_gain
        self.sample_s = sample_s
        self._integral = np.zeros(n)
        self._last_error = np.zeros(n)

    def stiffness_nm_per_rad(self, p_gain: np.ndarray) -> np.ndarray:
        """The linear range's stiffness for P-gain register values, at standstill."""
        return self.loop_gain * np.asarray(p_gain) / 128.0 * TICKS_PER_RAD * self.stall_torque_nm / PWM_FULL_UNITS

    def pwm_units(self, error_rad: np.ndarray, registers: PositionRegisters) -> np.ndarray:
        """The loop's PWM command for a position error (goal - present, rad), limited by PWM Limit."""
        error = np.asarray(error_rad) * TICKS_PER_RAD
        self._integral += error
        derivative = error - self._last_error
        self._last_error = error
        pid = registers.p_gain / 128.0 * error + registers.i_gain / 65536.0 * self._integral + registers.d_gain / 16.0 * derivative
        return _clip(self.loop_gain * pid, registers.pwm_limit)

    def torque_nm(self, pwm_units: np.ndarray, velocity_rad_s: np.ndarray, registers: PositionRegisters) -> np.ndarray:
        """Output torque of a PWM command at a joint speed: the motor line, capped by the current limit."""
        duty = np.asarray(pwm_units) / PWM_FULL_UNITS
        torque = self.stall_torque_nm * (duty - np.asarray(velocity_rad_s) / self.no_load_speed_rad_s)
        return _clip(torque, registers.current_limit * (CURRENT_UNIT_A * self.torque_per_a))

    def current_a(self, torque_nm: np.ndarray) -> np.ndarray:
        """The motor current of an output torque (the stall point's torque per ampere)."""
        return np.asarray(torque_nm) / self.torque_per_a

    def reset(self, servos: np.ndarray | slice = slice(None)) -> None:
        """Clear the loop's memory of the given servos (default all): torque off."""
        self._integral[servos] = 0.0
        self._last_error[servos] = 0.0


def _clip(values: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """`values` clipped to +-`limit` (np.clip costs several times more on a servo bus's few values)."""
    return np.minimum(np.maximum(values, -limit), limit)


def stall_torque_nm(rating: ServoRating, supply_v: float) -> float:
    """The stall torque at a supply voltage (scaled from the 12 V rating)."""
    return rating.stall_torque_nm * supply_v / RATING_VOLTAGE_V


def calibrated_loop_gain(model: str) -> float:
    """The loop's output scale g of a model: its identified stiffness over what the uncalibrated
    line gives at that P gain and voltage; 1 for a model without an identification."""
    calibration = LOOP_CALIBRATIONS.get(model)
    if calibration is None:
        return 1.0
    uncalibrated = (calibration.p_gain / 128.0 * TICKS_PER_RAD * stall_torque_nm(RATINGS_12V[model], calibration.supply_v)
                    / PWM_FULL_UNITS)
    return calibration.stiffness_nm_per_rad / uncalibrated
