"""ROBOTIS's `offset.yaml` (op3_tuning_module/data/offset.yaml, read by robotis_controller's
loadOffset): a top-level `offset:` map of joint name -> radians, and the offset tuner's
`init_pose_for_offset_tuner:` map (joint name -> radians, the pose it holds the robot in).

ROBOTIS applies `goal_value = rad2value(goal_rad + offset)` and `present_rad = value2rad(value) -
offset`, with value 2048 (half a turn of ticks) at 0 rad: the offset is a motor angle, as insactor's
`offset_rad` is (`motor_rad = direction * joint_rad + offset_rad`, ticks = zero_ticks + motor_rad *
ticks_per_rad). So ROBOTIS's offset = offset_rad + (zero_ticks - ticks_per_rev / 2) / ticks_per_rad,
and ROBOTIS's joint angle is direction * insactor's. Only the two-level block map that ROBOTIS's
tools write is read (comments and blank lines allowed), so no YAML library is needed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping

from insactor.errors import ConfigError
from insactor.hal.dynamixel.config import TickMap

OFFSET_KEY = "offset"
INIT_POSE_KEY = "init_pose_for_offset_tuner"


def robotis_shift_rad(m: TickMap) -> float:
    """ROBOTIS's offset minus insactor's offset_rad for one servo: where zero_ticks sits from ROBOTIS's 0 rad (value ticks_per_rev / 2)."""
    return (m.zero_ticks - m.ticks_per_rev // 2) / m.ticks_per_rad


def read_robotis_offsets(path: Path, joint_names: tuple[str, ...]) -> dict[str, float]:
    """The `offset:` map of a ROBOTIS offset.yaml (joint -> rad, as ROBOTIS applies it); ConfigError
    naming the file, the field (`offset.JOINT`, or the line) and the value."""
    if not path.is_file():
        raise ConfigError(path, "file", "a folder, not a ROBOTIS offset.yaml" if path.is_dir() else "no such file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise ConfigError(path, "file", "not text (a ROBOTIS offset.yaml)") from None
    maps = _two_level_map(path, text)
    if OFFSET_KEY not in maps:
        raise ConfigError(path, OFFSET_KEY, "missing (ROBOTIS's offset.yaml has a top-level `offset:` map of joint: rad)")
    offsets = {}
    for name, value in maps[OFFSET_KEY].items():
        if name not in joint_names:
            raise ConfigError(path, f"{OFFSET_KEY}.{name}", "no joint of that name in the robot config's [[joints]]")
        try:
            offsets[name] = float(value)
        except ValueError:
            raise ConfigError(path, f"{OFFSET_KEY}.{name}", f"expected a number (rad), got {value!r}") from None
        if not math.isfinite(offsets[name]):
            raise ConfigError(path, f"{OFFSET_KEY}.{name}", f"must be finite, got {value!r}")
    return offsets


def _two_level_map(path: Path, text: str) -> dict[str, dict[str, str]]:
    """{top-level key: {indented key: value text}} of a block-style YAML map of maps."""
    maps: dict[str, dict[str, str]] = {}
    current: dict[str, str] | None = None
    for number, line in enumerate(text.splitlines(), 1):
        content = line.split("#", 1)[0].rstrip()
        if not content.strip():
            continue
        key, colon, value = content.strip().partition(":")
        top = not line[0].isspace()
        if not colon or not key or (top and value.strip()) or (not top and current is None):
            raise ConfigError(path, f"line {number}", f"{line.strip()!r} is not part of a block map of `name:` and "
                                                      "indented `joint: rad` lines (what ROBOTIS's offset tuner writes)")
        if top:
            current = maps.setdefault(key.strip(), {})
        else:
            current[key.strip()] = value.strip()
    return maps


def robotis_yaml(offsets_rad: Mapping[str, float], init_pose_rad: Mapping[str, float], comment: str) -> str:
    """A ROBOTIS offset.yaml: `offset:` and `init_pose_for_offset_tuner:` (joint -> rad, in the order given)."""
    lines = [f"# {comment}", f"{OFFSET_KEY}:"]
    lines += [f"  {name}: {_yaml_float(v)}" for name, v in offsets_rad.items()]
    lines.append(f"{INIT_POSE_KEY}:")
    lines += [f"  {name}: {_yaml_float(v)}" for name, v in init_pose_rad.items()]
    return "\n".join(lines) + "\n"


def _yaml_float(value: float) -> str:
    """The float's shortest round-tripping text, with a decimal point before any exponent (YAML 1.1
    readers take `1e-05` for a string)."""
    text = repr(float(value) + 0.0)
    mantissa, e, exponent = text.partition("e")
    return text if not e or "." in mantissa else f"{mantissa}.0e{exponent}"
