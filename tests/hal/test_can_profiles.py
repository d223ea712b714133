"""Every motor profile against a reference written here from its maker's manual or firmware.

The reference tables and packers below are transcribed from the sources, not imported: the CubeMars
AK Series Actuator Driver Manual V1.0.8 (MIT ranges table p. 50, pack_cmd p. 50-51, reply fields
p. 49), Damiao's DM_CAN.py (Limit_Param, controlMIT, __process_packet; d0 = ID | ERR << 4) and
bgkatz/motorcontrol (main.c flash defaults, can.c pack_reply / unpack_cmd).
"""

import pytest

from insactor.hal.can.mit import MitCommand, decode_reply, encode_command
from insactor.hal.can.profiles import PROFILES

# model: (P max, V max, T max, KP max, KD max) of the symmetric ranges, reply length, status position
MANUAL = {
    "AK10-9": (12.5, 50.0, 65.0, 500.0, 5.0, 8, "d7"),
    "AK60-6": (12.5, 45.0, 15.0, 500.0, 5.0, 8, "d7"),
    "AK70-10": (12.5, 50.0, 25.0, 500.0, 5.0, 8, "d7"),
    "AK80-9": (12.5, 50.0, 18.0, 500.0, 5.0, 8, "d7"),
    "DM-J4310": (12.5, 30.0, 10.0, 500.0, 5.0, 8, "d0 high"),
    "katz-motorcontrol": (12.5, 65.0, 40.0, 500.0, 5.0, 7, None),  # T = I_MAX 40 A x KT 1 x GR 1
}
COMMANDS = [(0.0, 0.0, 0.0, 0.0, 0.0), (1.234, -3.21, 42.0, 1.5, -2.0), (-12.5, 9.9, 499.0, 4.99, 7.5),
            (12.5, -29.0, 0.1, 0.01, -9.5)]


def _unpack_cmd(d, p_max, v_max, t_max, kp_max, kd_max):
    """unpack_cmd of the manuals: codes from bytes, uint_to_float x * span / (2^bits - 1) + min."""
    def f(x, lo, hi, bits):
        return x * (hi - lo) / ((1 << bits) - 1) + lo
    return (f((d[0] << 8) | d[1], -p_max, p_max, 16), f((d[2] << 4) | (d[3] >> 4), -v_max, v_max, 12),
            f(((d[3] & 0xF) << 8) | d[4], 0.0, kp_max, 12), f((d[5] << 4) | (d[6] >> 4), 0.0, kd_max, 12),
            f(((d[6] & 0xF) << 8) | d[7], -t_max, t_max, 12))


def _pack_reply(model, motor_id, p, v, i, status):
    """The reply as each firmware packs it: the manual's byte table, 12/16-bit codes given."""
    state = [p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (i >> 8), i & 0xFF]
    if MANUAL[model][6] == "d7":
        return bytes([motor_id] + state + [40, status])        # d6 temperature, d7 error code
    if MANUAL[model][6] == "d0 high":
        return bytes([(motor_id & 0x0F) | status << 4] + state + [30, 35])  # d6 T_MOS, d7 T_rotor
    return bytes([motor_id] + state + [0x99])                  # d6 bus voltage


@pytest.mark.parametrize("model", MANUAL)
def test_profile_ranges_and_reply_length_are_the_sources(model):
    p_max, v_max, t_max, kp_max, kd_max, length, _ = MANUAL[model]
    r = PROFILES[model].ranges
    assert (r.p_rad, r.v_rad_s, r.t_nm, r.kp, r.kd, PROFILES[model].reply.length) == (
        (-p_max, p_max), (-v_max, v_max), (-t_max, t_max), (0.0, kp_max), (0.0, kd_max), length)


@pytest.mark.parametrize("model", MANUAL)
def test_command_decodes_on_the_manuals_unpacker_within_half_a_code(model):
    p_max, v_max, t_max, kp_max, kd_max, _, _ = MANUAL[model]
    half = [p_max / 65535, v_max / 4095, kp_max / 8190, kd_max / 8190, t_max / 4095]
    for values in COMMANDS:
        clipped = (min(max(values[0], -p_max), p_max), min(max(values[1], -v_max), v_max), min(values[2], kp_max),
                   min(values[3], kd_max), min(max(values[4], -t_max), t_max))
        decoded = _unpack_cmd(encode_command(MitCommand(*values), PROFILES[model].ranges), p_max, v_max, t_max, kp_max, kd_max)
        assert all(abs(d - c) <= h * (1 + 1e-9) for d, c, h in zip(decoded, clipped, half)), (values, decoded)


@pytest.mark.parametrize("model", MANUAL)
def test_reply_packed_as_the_firmware_packs_it_decodes_to_its_values(model):
    p_max, v_max, t_max, _, _, _, _ = MANUAL[model]
    profile = PROFILES[model]
    status = 0 if profile.reply.status.value == "none" else 1
    reply = decode_reply(_pack_reply(model, 5, 40000, 1000, 3000, status), profile.reply, profile.ranges)
    assert (reply.motor_id, reply.p_rad, reply.v_rad_s, reply.t_nm, reply.status) == (
        5, 40000 * 2 * p_max / 65535 - p_max, 1000 * 2 * v_max / 4095 - v_max, 3000 * 2 * t_max / 4095 - t_max, status)


def test_damiao_reply_names_the_motor_by_the_low_nibble_and_carries_its_state_in_the_high():
    profile = PROFILES["DM-J4310"]
    reply = decode_reply(_pack_reply("DM-J4310", 3, 0, 0, 0, 0xA), profile.reply, profile.ranges)
    assert (reply.motor_id, reply.status) == (3, 0xA)


@pytest.mark.parametrize("model, status, cause", [
    ("DM-J4310", 0xA, "motor reports over-current (status 0xA)"),
    ("DM-J4310", 0xD, "motor reports communication loss (status 0xD)"),
    ("DM-J4310", 0x5, "motor reports a status code its maker does not list (status 0x5)"),
    ("AK80-9", 2, "motor reports over-current (status 0x2)"),
    ("AK10-9", 5, "motor reports an encoder fault (status 0x5)"),
])
def test_a_fault_status_names_its_cause(model, status, cause):
    assert PROFILES[model].fault_cause(status) == cause


@pytest.mark.parametrize("model, status", [("DM-J4310", 0), ("DM-J4310", 1), ("AK70-10", 0), ("katz-motorcontrol", 0)])
def test_a_working_motors_status_is_no_fault(model, status):
    assert PROFILES[model].fault_cause(status) is None


@pytest.mark.parametrize("model, ratio", [("AK10-9", 9.0), ("AK60-6", 6.0), ("AK70-10", 10.0), ("AK80-9", 9.0),
                                          ("DM-J4310", 10.0), ("katz-motorcontrol", None)])
def test_gear_ratio_is_the_makers_or_none(model, ratio):
    assert PROFILES[model].gear_ratio == ratio
