"""MIT-mode motor profiles: per model its firmware's ranges, its reply, its ids and its status codes.

A robot config names the model per joint (`hardware.model`); the profile fixes how the motor
encodes commands and replies. A config may override a range (`p_range_rad`, `v_range_rad_s`,
`kp_range`, `kd_range`, `t_range_nm`) only where the model's firmware lets it be set
(`flashable`), only to the values the motor was flashed with, and never beyond the model's range
here: the motor decodes with what it was flashed with, so a config that disagrees sends other
gains than it means. A firmware flashed wider than a profile needs a profile of its own.

Sources (the figures in each row come from the one named there):
- CubeMars "AK Series Actuator Driver Manual V1.0.8" (cubemars.com), section 5.3 MIT power mode,
  pp. 48-51: the enter/exit/zero frames, command and reply layout, reply identifier "0X00 + Drive
  ID", reply fields d6 motor temperature and d7 error code, and the table of P, V, T, Kp, Kd ranges
  per module. The error code meanings are the manual's for its servo-mode reply (p. 39), which
  carries the same error byte. Gear ratio: the model name's second number ("AK80-9 ... 9 stands
  for reduction ratio", CubeMars AK Series Dynamical Modular Instruction, 2.2). The manual gives no
  torque constant.
- Damiao DM-J4310-2EC V1.1: ranges and reply decoding as in Damiao's DM_CAN.py
  (github cmjang/DM_Control_Python at 7da9387: `Limit_Param` [12.5, 30, 10] for DM4310, kp 0-500,
  kd 0-5, reply id in `data[0] & 0x0f` on the master id); state codes in d0's high nibble (0
  disabled, 1 enabled, 8-E faults) as the Damiao drivers decode them; torque constant, reduction
  ratio and default PMAX/VMAX/TMAX from the Damiao specification table reproduced in the Seeed Studio
  wiki "Damiao Series Motors" (J4310-2EC V1.1 row). PMAX, VMAX and TMAX are settable registers.
- Katz firmware: github bgkatz/motorcontrol at 3586419 (Core/Src/main.c defaults for unset flash:
  P_MIN/P_MAX -12.5/12.5, V_MIN/V_MAX -65/65, KP_MAX 500, KD_MAX 5, I_MAX 40 A, KT 1, GR 1, the
  torque range being +-I_MAX KT GR; Core/Src/can.c: 7-byte reply, d6 bus voltage, sent to CAN_MASTER;
  Core/Src/fsm.c: CAN ID and master ID 0-127, KD_MAX at most 5). KT and GR are flash settings with
  placeholder defaults, so the profile gives no torque constant or gear ratio.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from insactor.hal.can.mit import MitRanges, ReplyFormat, StatusField

RANGE_FIELDS = ("p_rad", "v_rad_s", "kp", "kd", "t_nm")


class ReplyId(enum.Enum):
    """Which arbitration id a motor's reply comes on."""

    MASTER = "master"   # the bus's master_id (d0 names the motor)
    MOTOR = "motor"     # the motor's own id ("0X00 + Drive ID")


@dataclass(frozen=True)
class MotorProfile:
    """One motor model as its firmware ships: ranges, reply, ids, status codes, maker's figures."""

    model: str
    ranges: MitRanges
    flashable: frozenset[str]                   # RANGE_FIELDS the firmware lets one set
    reply: ReplyFormat
    reply_ids: tuple[ReplyId, ...]              # the rules its firmwares use; the first is the default
    id_range: tuple[int, int]                   # motor ids the firmware takes and the reply tells apart
    ok_status: frozenset[int]                   # status codes of a working motor
    status_causes: tuple[tuple[int, str], ...]  # the maker's meaning of each fault code
    torque_constant_nm_per_a: float | None      # None: the source gives none
    gear_ratio: float | None
    source: str

    def fault_cause(self, status: int) -> str | None:
        """None for a working motor's status code, else what the code means, naming the code."""
        if status in self.ok_status:
            return None
        cause = dict(self.status_causes).get(status, "a status code its maker does not list")
        return f"motor reports {cause} (status 0x{status:X})"


def _ranges(v_rad_s: float, t_nm: float, p_rad: float = 12.5, kp: float = 500.0, kd: float = 5.0) -> MitRanges:
    return MitRanges((-p_rad, p_rad), (-v_rad_s, v_rad_s), (0.0, kp), (0.0, kd), (-t_nm, t_nm))


_CUBEMARS_MANUAL = "CubeMars AK Series Actuator Driver Manual V1.0.8, 5.3 MIT power mode, pp. 48-51"
_CUBEMARS_REPLY = ReplyFormat(8, StatusField.LAST_BYTE)
_CUBEMARS_FAULTS = ((1, "over-temperature"), (2, "over-current"), (3, "over-voltage"), (4, "under-voltage"),
                    (5, "an encoder fault"), (6, "phase current unbalance (the hardware may be damaged)"))


def _cubemars(model: str, v_rad_s: float, t_nm: float, gear_ratio: float) -> MotorProfile:
    return MotorProfile(model, _ranges(v_rad_s, t_nm), frozenset(), _CUBEMARS_REPLY, (ReplyId.MOTOR, ReplyId.MASTER),
                        (0, 255), frozenset({0}), _CUBEMARS_FAULTS, None, gear_ratio, _CUBEMARS_MANUAL)


PROFILES: dict[str, MotorProfile] = {p.model: p for p in (
    # CubeMars: fixed ranges; V and T from the manual's table (p. 50), P +-12.5, Kp 0-500, Kd 0-5 for all;
    # d0 is the one-byte driver id (p. 49).
    _cubemars("AK10-9", 50.0, 65.0, 9.0),
    _cubemars("AK60-6", 45.0, 15.0, 6.0),
    _cubemars("AK70-10", 50.0, 25.0, 10.0),
    _cubemars("AK80-9", 50.0, 18.0, 9.0),
    MotorProfile(
        "DM-J4310", _ranges(30.0, 10.0), frozenset({"p_rad", "v_rad_s", "t_nm"}), ReplyFormat(8, StatusField.ID_HIGH_NIBBLE),
        (ReplyId.MASTER,), (0, 15), frozenset({0, 1}),
        ((0x8, "over-voltage"), (0x9, "under-voltage"), (0xA, "over-current"), (0xB, "MOS over-temperature"),
         (0xC, "coil over-temperature"), (0xD, "communication loss"), (0xE, "overload")),
        0.945, 10.0,
        "DM_CAN.py (cmjang/DM_Control_Python 7da9387); Damiao J4310-2EC V1.1 specification (Seeed Studio wiki)"),
    MotorProfile(
        "katz-motorcontrol", _ranges(65.0, 40.0), frozenset(RANGE_FIELDS), ReplyFormat(7, StatusField.NONE),
        (ReplyId.MASTER,), (0, 127), frozenset({0}), (), None, None,
        "bgkatz/motorcontrol 3586419: Core/Src/main.c defaults, Core/Src/can.c, Core/Src/fsm.c"),
)}
