"""The OP3's OpenCR sub-controller on an emulated Dynamixel chain: id 200, model number 0x7400, its
control table (`hal/imu/opencr.py`), the sensor registers refreshed from the MuJoCo plant's IMU site
at every read, in ROBOTIS's scaling and board axes.

The emulated firmware's filter is ideal: its roll, pitch and yaw are the IMU site's true
orientation turned into the board's axes, yaw counted from the heading at the first read (the
firmware's filter starts at its power-up heading); gyro and acc are the site's gyro and
accelerometer, quantised and clipped to the int16 ranges (+-2000 deg/s, +-2 g). Present voltage
is the bus's supply; `buttons` is what a test presses. Without a plant it reads as a level
board at rest. It answers Ping, Read, Write and Bulk Read like a servo (not Fast Sync Read: its
firmware version is below 45), and takes the injected faults of `ServoFaults`.
"""

from __future__ import annotations

import numpy as np

from insactor.hal.dynamixel.control_table import RATING_VOLTAGE_V
from insactor.hal.emulators.chain_device import EmulatedDevice
from insactor.hal.emulators.plant import MujocoPlant
from insactor.hal.imu.euler import rpy_from_quat
from insactor.hal.imu.opencr import (DEFAULT_ID, REGISTERS, SENSOR_BLOCK_ADDRESS, SENSOR_BLOCK_BYTES, STANDARD_GRAVITY_M_S2,
                                     TABLE_SIZE_BYTES, VOLTAGE_UNIT_V, encode_sensor_block)
from insactor.hal.interface import ImuReading


class EmulatedOpenCr(EmulatedDevice):
    """The OpenCR on a chain, fed by `plant`'s IMU site (None: level and still)."""

    def __init__(self, plant: MujocoPlant | None, device_id: int = DEFAULT_ID, supply_v: float = RATING_VOLTAGE_V):
        super().__init__(REGISTERS, TABLE_SIZE_BYTES, device_id)
        self.plant = plant
        self.supply_v = supply_v
        self.buttons = 0
        self._heading_zero_rad: float | None = None
        self._set(self.registers["present_voltage"].address, 1, round(supply_v / VOLTAGE_UNIT_V))

    def _sense(self) -> None:
        reading = self.plant.read_imu() if self.plant is not None else _level_at_rest()
        if self._heading_zero_rad is None:
            self._heading_zero_rad = rpy_from_quat(reading.quat_wxyz)[2]
        block = encode_sensor_block(reading, self._heading_zero_rad, self.supply_v, self.buttons)
        self.table[SENSOR_BLOCK_ADDRESS:SENSOR_BLOCK_ADDRESS + SENSOR_BLOCK_BYTES] = block


def _level_at_rest() -> ImuReading:
    return ImuReading(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2]), 0.0)
