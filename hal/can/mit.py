"""The MIT-mode wire format: 8-byte PD command, state reply, enter/exit/zero frames.

Command (to arbitration id = motor id): p 16 bit, v 12, kp 12, kd 12, t_ff 12:
d0 = p >> 8, d1 = p & FF, d2 = v >> 4, d3 = (v & F) << 4 | kp >> 8, d4 = kp & FF, d5 = kd >> 4,
d6 = (kd & F) << 4 | t >> 8, d7 = t & FF. Reply: d0 the motor id, d1-2 p (16 bit), d3 v[11:4],
d4 v[3:0] << 4 | i[11:8], d5 i[7:0], then what the firmware adds (`ReplyFormat`). A value x in
[lo, hi] is sent as the unsigned u = (x - lo) (2^bits - 1) / (hi - lo); the ranges are the motor
firmware's (`profiles.py`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

ENTER_MOTOR_MODE = bytes([0xFF] * 7 + [0xFC])
EXIT_MOTOR_MODE = bytes([0xFF] * 7 + [0xFD])
SET_ZERO = bytes([0xFF] * 7 + [0xFE])
P_BITS, V_BITS, KP_BITS, KD_BITS, T_BITS = 16, 12, 12, 12, 12


@dataclass(frozen=True)
class MitRanges:
    """Value ranges of a motor's firmware: position (rad), velocity (rad/s), kp, kd, torque (N m)."""

    p_rad: tuple[float, float]
    v_rad_s: tuple[float, float]
    kp: tuple[float, float]
    kd: tuple[float, float]
    t_nm: tuple[float, float]


class StatusField(enum.Enum):
    """Where a reply carries the motor's status code."""

    NONE = "none"                # no status in the reply
    LAST_BYTE = "last byte"      # d7 = error code (d6 temperature)
    ID_HIGH_NIBBLE = "d0 high"   # d0 = id & F | status << 4 (the id's low 4 bits only)


@dataclass(frozen=True)
class ReplyFormat:
    """A firmware's state reply: its exact data length and where its status code sits."""

    length: int
    status: StatusField

    @property
    def id_mask(self) -> int:
        """The bits of d0 that carry the motor id."""
        return 0x0F if self.status is StatusField.ID_HIGH_NIBBLE else 0xFF


@dataclass(frozen=True)
class MitCommand:
    """One PD command in the motor frame: torque = kp (p - q) + kd (v - qdot) + t_ff."""

    p_rad: float
    v_rad_s: float
    kp: float
    kd: float
    t_nm: float


@dataclass(frozen=True)
class MitReply:
    """One state reply in the motor frame; `status` is the firmware's status code (0 where none)."""

    motor_id: int
    p_rad: float
    v_rad_s: float
    t_nm: float
    status: int = 0


@dataclass(frozen=True)
class ReplyCodes:
    """The raw fields of a reply: the id bits of d0, the p, v and torque codes and the status code."""

    motor_id: int
    p: int
    v: int
    t: int
    status: int


def to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """x clipped to [lo, hi] as the nearest `bits`-bit code (NaN -> the code nearest 0)."""
    top = (1 << bits) - 1
    if math.isnan(x):
        x = 0.0
    return int(round((min(max(x, lo), hi) - lo) * top / (hi - lo)))


def from_uint(u: int, lo: float, hi: float, bits: int) -> float:
    """The value of a `bits`-bit code in [lo, hi]."""
    return lo + u * (hi - lo) / ((1 << bits) - 1)


def pack_command(p: int, v: int, kp: int, kd: int, t: int) -> bytes:
    """8 command bytes from already-quantised codes."""
    return bytes([p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (kp >> 8), kp & 0xFF,
                  kd >> 4, ((kd & 0xF) << 4) | (t >> 8), t & 0xFF])


def encode_command(c: MitCommand, r: MitRanges) -> bytes:
    """8 command bytes of a command (each value clipped to its range)."""
    return pack_command(to_uint(c.p_rad, *r.p_rad, P_BITS), to_uint(c.v_rad_s, *r.v_rad_s, V_BITS),
                        to_uint(c.kp, *r.kp, KP_BITS), to_uint(c.kd, *r.kd, KD_BITS), to_uint(c.t_nm, *r.t_nm, T_BITS))


def decode_command(d: bytes, r: MitRanges) -> MitCommand:
    """The command in 8 command bytes."""
    p = (d[0] << 8) | d[1]
    v = (d[2] << 4) | (d[3] >> 4)
    kp = ((d[3] & 0xF) << 8) | d[4]
    kd = (d[5] << 4) | (d[6] >> 4)
    t = ((d[6] & 0xF) << 8) | d[7]
    return MitCommand(from_uint(p, *r.p_rad, P_BITS), from_uint(v, *r.v_rad_s, V_BITS),
                      from_uint(kp, *r.kp, KP_BITS), from_uint(kd, *r.kd, KD_BITS), from_uint(t, *r.t_nm, T_BITS))


def encode_reply(reply: MitReply, fmt: ReplyFormat, r: MitRanges) -> bytes:
    """`fmt.length` reply bytes of a state reply (bytes the format does not define are 0)."""
    p = to_uint(reply.p_rad, *r.p_rad, P_BITS)
    v = to_uint(reply.v_rad_s, *r.v_rad_s, V_BITS)
    i = to_uint(reply.t_nm, *r.t_nm, T_BITS)
    d = bytearray([reply.motor_id & fmt.id_mask, p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (i >> 8), i & 0xFF])
    d += bytes(fmt.length - len(d))
    if fmt.status is StatusField.ID_HIGH_NIBBLE:
        d[0] |= reply.status << 4
    elif fmt.status is StatusField.LAST_BYTE:
        d[7] = reply.status
    return bytes(d)


def reply_codes(d: bytes, fmt: ReplyFormat) -> ReplyCodes:
    """The raw fields of reply bytes of format `fmt` (length already checked)."""
    if fmt.status is StatusField.LAST_BYTE:
        status = d[7]
    elif fmt.status is StatusField.ID_HIGH_NIBBLE:
        status = d[0] >> 4
    else:
        status = 0
    return ReplyCodes(d[0] & fmt.id_mask, (d[1] << 8) | d[2], (d[3] << 4) | (d[4] >> 4), ((d[4] & 0xF) << 8) | d[5], status)


def decode_reply(d: bytes, fmt: ReplyFormat, r: MitRanges) -> MitReply:
    """The state reply in reply bytes of format `fmt`."""
    c = reply_codes(d, fmt)
    return MitReply(c.motor_id, from_uint(c.p, *r.p_rad, P_BITS), from_uint(c.v, *r.v_rad_s, V_BITS),
                    from_uint(c.t, *r.t_nm, T_BITS), c.status)
