"""The X-series control table (Protocol 2.0) as data, plus the model numbers and units we use.

Addresses and sizes follow the ROBOTIS e-Manual for XL430/XM430/XM540 (identical layout).
EEPROM registers (address < 64) can be written only with torque off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Register:
    """One control-table entry: address, size in bytes, writable, signed, default value."""

    name: str
    address: int
    size: int
    writable: bool
    signed: bool = False
    default: int = 0

    @property
    def eeprom(self) -> bool:
        """True for EEPROM registers (writable only with torque off)."""
        return self.address < EEPROM_END


EEPROM_END = 64
TABLE_SIZE_BYTES = 147

REGISTERS: tuple[Register, ...] = (
    Register("model_number", 0, 2, False),
    Register("model_information", 2, 4, False),
    Register("firmware_version", 6, 1, False, default=48),
    Register("id", 7, 1, True, default=1),
    Register("baud_rate", 8, 1, True, default=1),
    Register("return_delay_time", 9, 1, True, default=250),
    Register("drive_mode", 10, 1, True),
    Register("operating_mode", 11, 1, True, default=3),
    Register("secondary_id", 12, 1, True, default=255),
    Register("protocol_type", 13, 1, True, default=2),
    Register("homing_offset", 20, 4, True, signed=True),
    Register("moving_threshold", 24, 4, True, default=10),
    Register("temperature_limit", 31, 1, True, default=80),
    Register("max_voltage_limit", 32, 2, True, default=160),
    Register("min_voltage_limit", 34, 2, True, default=95),
    Register("pwm_limit", 36, 2, True, default=885),
    Register("current_limit", 38, 2, True, default=1193),
    Register("velocity_limit", 44, 4, True, default=200),
    Register("max_position_limit", 48, 4, True, default=4095),
    Register("min_position_limit", 52, 4, True, default=0),
    Register("shutdown", 63, 1, True, default=52),
    Register("torque_enable", 64, 1, True),
    Register("led", 65, 1, True),
    Register("status_return_level", 68, 1, True, default=2),
    Register("registered_instruction", 69, 1, False),
    Register("hardware_error_status", 70, 1, False),
    Register("velocity_i_gain", 76, 2, True, default=1920),
    Register("velocity_p_gain", 78, 2, True, default=100),
    Register("position_d_gain", 80, 2, True),
    Register("position_i_gain", 82, 2, True),
    Register("position_p_gain", 84, 2, True, default=800),
    Register("feedforward_2nd_gain", 88, 2, True),
    Register("feedforward_1st_gain", 90, 2, True),
    Register("bus_watchdog", 98, 1, True, signed=True),
    Register("goal_pwm", 100, 2, True, signed=True, default=885),
    Register("goal_current", 102, 2, True, signed=True, default=1193),
    Register("goal_velocity", 104, 4, True, signed=True),
    Register("profile_acceleration", 108, 4, True),
    Register("profile_velocity", 112, 4, True),
    Register("goal_position", 116, 4, True, signed=True),
    Register("realtime_tick", 120, 2, False),
    Register("moving", 122, 1, False),
    Register("moving_status", 123, 1, False),
    Register("present_pwm", 124, 2, False, signed=True),
    Register("present_current", 126, 2, False, signed=True),
    Register("present_velocity", 128, 4, False, signed=True),
    Register("present_position", 132, 4, False, signed=True),
    Register("velocity_trajectory", 136, 4, False, signed=True),
    Register("position_trajectory", 140, 4, False, signed=True),
    Register("present_input_voltage", 144, 2, False, default=120),
    Register("present_temperature", 146, 1, False, default=35),
)

BY_NAME: dict[str, Register] = {r.name: r for r in REGISTERS}

MODEL_NUMBERS: dict[str, int] = {
    "XL430-W250": 1060,
    "XM430-W210": 1030,
    "XM430-W350": 1020,
    "XM540-W150": 1130,
    "XM540-W270": 1120,
}



@dataclass(frozen=True)
class ServoRating:
    """What a servo model can deliver at 12.0 V, from its ROBOTIS e-manual specifications page:
    the stall torque (N*m), the current it draws stalled (A) and the no-load speed (rad/s)."""

    stall_torque_nm: float
    stall_current_a: float
    no_load_speed_rad_s: float


RPM_TO_RAD_S = 2.0 * math.pi / 60.0
RATING_VOLTAGE_V = 12.0
RATINGS_12V: dict[str, ServoRating] = {
    "XM430-W350": ServoRating(4.1, 2.3, 46 * RPM_TO_RAD_S),
    "XM540-W150": ServoRating(7.3, 4.4, 53 * RPM_TO_RAD_S),
    "XM540-W270": ServoRating(10.6, 4.4, 30 * RPM_TO_RAD_S),
}
"""Ratings of the models a joint's limits are checked against (a model without one is refused)."""

TICKS_PER_REV = 4096
PWM_FULL_UNITS = 885
"""PWM register value of a 100 % duty (0.113 % per unit)."""
CURRENT_UNIT_A = 2.69e-3
"""Current registers' unit (XM430, XM540)."""
VELOCITY_UNIT_RAD_S = 0.229 * 2.0 * math.pi / 60.0
OPERATING_MODE_POSITION = 3
FAST_SYNC_READ_MIN_FIRMWARE = 45  # X-series firmware that answers Fast Sync Read (0x8A)
BUS_WATCHDOG_UNIT_MS = 20
BUS_WATCHDOG_MAX_UNITS = 127
BUS_WATCHDOG_ERROR = -1

HARDWARE_ERROR_BITS: dict[int, str] = {
    0: "input voltage error",
    2: "overheating error",
    3: "motor encoder error",
    4: "electrical shock error",
    5: "overload error",
}

BAUD_RATE_CODES: dict[int, int] = {
    9600: 0, 57600: 1, 115200: 2, 1_000_000: 3, 2_000_000: 4, 3_000_000: 5, 4_000_000: 6, 4_500_000: 7,
}


def describe_hardware_error(status: int) -> str:
    """The Hardware Error Status bits as words (e.g. 'overload error, overheating error')."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if status & (1 << bit)]
    return ", ".join(names) if names else f"unknown hardware error 0x{status:02x}"


def address_map(registers: tuple[Register, ...], table_size: int) -> tuple[Register | None, ...]:
    """Per byte address of a control table, the register that holds it (None for a reserved byte)."""
    return tuple(next((r for r in registers if r.address <= a < r.address + r.size), None) for a in range(table_size))


_AT_ADDRESS = address_map(REGISTERS, TABLE_SIZE_BYTES)


def register_at(address: int) -> Register | None:
    """The register that holds byte `address`, or None for a reserved byte (or outside the table)."""
    return _AT_ADDRESS[address] if 0 <= address < TABLE_SIZE_BYTES else None
