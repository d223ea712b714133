"""What every device on an emulated Dynamixel chain has: a control table (its registers as data),
the faults a test injects into its replies, and the time it last heard an instruction.

Reads return the table's bytes after `_sense()` refreshes what the device measures; a write is
refused with the access error when it touches a read-only or locked register or only part of one
(nothing is applied then), with a device's own error code from `_refuse`, and otherwise applied
whole, then `_written()` runs. A device without a Bus Watchdog never arms one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from insactor.hal.dynamixel.control_table import Register, address_map
from insactor.hal.emulators import dxl_wire as w


@dataclass
class ServoFaults:
    """Injected faults of one device; counters count down per status packet (or Fast Sync Read block)."""

    silent: bool = False
    missing_replies: int = 0
    bad_crc_replies: int = 0
    truncated_replies: int = 0
    reply_as_id: int | None = None


class EmulatedDevice:
    """A Protocol 2.0 device on a `DynamixelChain`: its control table and injected faults."""

    def __init__(self, registers: tuple[Register, ...], table_size: int, device_id: int):
        self.registers: dict[str, Register] = {r.name: r for r in registers}
        self.table = bytearray(table_size)
        self._at = address_map(registers, table_size)
        for r in registers:
            self._set(r.address, r.size, r.default)
        self._set(self.registers["id"].address, 1, device_id)
        self.faults = ServoFaults()
        self.last_instruction_s = time.monotonic()

    @property
    def id(self) -> int:
        """The device's id (its `id` register)."""
        return self.table[self.registers["id"].address]

    def value(self, name: str) -> int:
        """A register's value by name (signed where the register is)."""
        r = self.registers[name]
        return int.from_bytes(self.table[r.address:r.address + r.size], "little", signed=r.signed)

    @property
    def watchdog_armed(self) -> bool:
        """True while a Bus Watchdog watches (never, unless the device has one)."""
        return False

    def heard(self, now_s: float) -> None:
        """An instruction packet for this device arrived."""
        self.last_instruction_s = now_s

    def check_watchdog(self, now_s: float) -> None:
        """Act on a Bus Watchdog timeout (nothing, unless the device has one)."""

    def error_byte(self, error: int) -> int:
        """The status error byte for an error code."""
        return error

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        """(error code, data) of a Read of `length` bytes at `address`."""
        if length < 1 or address + length > len(self.table):
            return w.ERR_ACCESS, b""
        self._sense()
        return 0, bytes(self.table[address:address + length])

    def write(self, address: int, data: bytes) -> int:
        """Error code of a Write of `data` at `address`; nothing is applied when it is not 0."""
        if not data or address + len(data) > len(self.table):
            return w.ERR_ACCESS
        touched = {self._at[a] for a in range(address, address + len(data))} - {None}
        for r in touched:
            if not r.writable or self._locked(r) or r.address < address or r.address + r.size > address + len(data):
                return w.ERR_ACCESS
        new = bytearray(self.table)
        new[address:address + len(data)] = data
        for r in touched:
            error = self._refuse(r, int.from_bytes(new[r.address:r.address + r.size], "little", signed=r.signed))
            if error:
                return error
        self.table[:] = new
        self._written()
        return 0

    def _set(self, address: int, size: int, value: int) -> None:
        self.table[address:address + size] = (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")

    def _sense(self) -> None:
        """Refresh the measured registers before a read."""

    def _locked(self, register: Register) -> bool:
        """Whether a writable register refuses writes now."""
        return False

    def _refuse(self, register: Register, value: int) -> int:
        """The error code that refuses writing `value` to `register` (0: accepted)."""
        return 0

    def _written(self) -> None:
        """React to an applied write."""
