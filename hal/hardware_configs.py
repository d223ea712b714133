"""Generates the example hardware configs (Dynamixel, CAN) from the simulated humanoid's config.

The joints, limits and gains are copied from configs/robots/humanoid.toml; only the servo mapping
(bus, id, direction, offset, hardware) and the IMU (a WitMotion on a USB serial adapter, mounted
aligned with the pelvis) are added, so the hardware configs never drift from the sim. The CAN
config is a software-in-the-loop example on real motor profiles (`hal/can/profiles.py`): the 45 kg
mocap humanoid needs joint kd up to 20 where an MIT motor's kd ends at 5, so every motor drives its
joint through a 2:1 reduction (a belt, say; no such robot is built), and each joint's max_torque_nm
is capped at what its motor gives through it; it is marked software-in-the-loop
(`software_in_the_loop = true`) and runs on emulated buses only. The Dynamixel config keeps the sim's torques, far
beyond its servos' (an XM540-W270 stalls at 10.6 N*m), so it is marked software-in-the-loop
(`software_in_the_loop = true`) and runs on emulated buses only.
Regenerate after editing humanoid.toml: `python -m insactor.hal.hardware_configs`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from insactor.hal.can.profiles import PROFILES
from insactor.robot import builtin_robot_path

_UPPER = ("chest", "neck", "shoulder", "elbow")

BUS_WATCHDOG_MS = 200
DYNAMIXEL_BUSES = {
    "upper": {"kind": "dynamixel", "port": "/dev/ttyUSB0", "baudrate": 4_000_000, "latency_timer_ms": 1.0,
              "bus_watchdog_ms": BUS_WATCHDOG_MS},
    "lower": {"kind": "dynamixel", "port": "/dev/ttyUSB1", "baudrate": 4_000_000, "latency_timer_ms": 1.0,
              "bus_watchdog_ms": BUS_WATCHDOG_MS},
}
# can_upper's master id is not 0: Damiao advise against a master id of 0 for their motors (the neck).
CAN_BUSES = {
    "can_upper": {"kind": "can", "interface": "socketcan", "channel": "can0", "bitrate": 1_000_000, "master_id": 0x10,
                  "motor_timeout_ms": 100.0},
    "can_lower": {"kind": "can", "interface": "socketcan", "channel": "can1", "bitrate": 1_000_000, "master_id": 0,
                  "motor_timeout_ms": 100.0},
}
DYNAMIXEL_IMU = {"driver": "witmotion", "port": "/dev/ttyUSB2", "baudrate": 115200, "mount_rpy_deg": [0.0, 0.0, 0.0]}
CAN_IMU = {**DYNAMIXEL_IMU, "port": "/dev/ttyUSB0"}
# Motor model by joint name part: the strongest CubeMars for the torso and legs, Damiao on the neck.
_CAN_MODELS = {"chest": "AK10-9", "hip": "AK10-9", "knee": "AK10-9", "shoulder": "AK70-10", "ankle": "AK70-10",
               "elbow": "AK80-9", "neck": "DM-J4310"}
CAN_REDUCTION = 2.0


def _is_upper(name: str) -> bool:
    return any(part in name for part in _UPPER)


def _direction(name: str) -> int:
    """Left-side roll and yaw servos are mounted mirrored."""
    return -1 if name.startswith("left_") and name.endswith(("_roll", "_yaw")) else 1


def dynamixel_config(sim: dict[str, Any]) -> dict[str, Any]:
    """The humanoid on two Dynamixel buses: torso, neck and arms on 'upper', legs on 'lower'."""
    next_id = {"upper": 1, "lower": 1}
    joints = []
    for j in sim["joints"]:
        bus = "upper" if _is_upper(j["name"]) else "lower"
        model = "XM430-W350" if j["name"].startswith(("neck", "right_shoulder", "left_shoulder")) or "elbow" in j["name"] else "XM540-W270"
        joints.append({**j, "bus": bus, "id": next_id[bus], "direction": _direction(j["name"]), "offset_rad": 0.0,
                       "hardware": {"model": model, "ticks_per_rev": 4096, "zero_ticks": 2048}})
        next_id[bus] += 1
    return {**{k: v for k, v in sim.items() if k not in ("joints", "buses", "robot")}, "robot": {**sim["robot"], "software_in_the_loop": True},
            "imu": DYNAMIXEL_IMU, "buses": DYNAMIXEL_BUSES, "joints": joints}


def can_config(sim: dict[str, Any]) -> dict[str, Any]:
    """The humanoid on two CAN buses of MIT-mode motors through a 2:1 reduction: torso, neck and arms
    on can0, legs on can1; max_torque_nm capped at what the motor gives."""
    next_id = {"can_upper": 1, "can_lower": 1}
    joints = []
    for j in sim["joints"]:
        bus = "can_upper" if _is_upper(j["name"]) else "can_lower"
        model = next(m for part, m in _CAN_MODELS.items() if part in j["name"])
        lo, hi = PROFILES[model].ranges.t_nm
        max_torque_nm = min(j["max_torque_nm"], CAN_REDUCTION * min(-lo, hi))
        joints.append({**j, "max_torque_nm": max_torque_nm, "bus": bus, "id": next_id[bus], "direction": _direction(j["name"]),
                       "offset_rad": 0.0, "hardware": {"model": model, "reduction": CAN_REDUCTION}})
        next_id[bus] += 1
    return {**{k: v for k, v in sim.items() if k not in ("joints", "buses", "robot")}, "robot": {**sim["robot"], "software_in_the_loop": True},
            "imu": CAN_IMU, "buses": CAN_BUSES, "joints": joints}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def to_toml(config: dict[str, Any], header: str) -> str:
    """TOML text of a robot config ([robot], [fall], [safety], [imu], [standing_pose_rad], [retarget] with
    its [[retarget.key_points]], [buses.NAME] tables, [[joints]] array)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    for table in ("robot", "fall", "safety", "imu", "standing_pose_rad", "retarget"):
        if table in config:
            scalars = {k: v for k, v in config[table].items() if not _is_table_array(v)}
            lines += ["", f"[{table}]"] + [f"{k} = {_value(v)}" for k, v in scalars.items()]
            for key in [k for k in config[table] if k not in scalars]:
                for item in config[table][key]:
                    lines += ["", f"[[{table}.{key}]]"] + [f"{k} = {_value(v)}" for k, v in item.items()]
    for name, bus in config["buses"].items():
        lines += ["", f"[buses.{name}]"] + [f"{k} = {_value(v)}" for k, v in bus.items()]
    for j in config["joints"]:
        lines += ["", "[[joints]]"] + [f"{k} = {_value(v)}" for k, v in j.items()]
    return "\n".join(lines) + "\n"


DYNAMIXEL_WHAT = ("Dynamixel X-series servos, two buses: a software-in-the-loop example (software_in_the_loop):\n"
                  "its joints need more torque than those servos have, so it runs on emulated buses only")
CAN_WHAT = ("MIT-mode CAN motors, two buses: a software-in-the-loop example (software_in_the_loop) on real motor profiles\n"
            "(CubeMars AK10-9, AK70-10, AK80-9; Damiao DM-J4310) driving the joints through a 2:1 reduction\n"
            "that no built robot has; max_torque_nm is capped at what each motor gives through it")
_HEADER = ("The humanoid of humanoid.toml on {what}.\n"
           "Generated by `python -m insactor.hal.hardware_configs` from humanoid.toml: edit that file and regenerate;\n"
           "only [imu] and the joints' bus, id, direction, offset_rad and hardware are added here.")


def write_configs(robots_dir: Path | None = None) -> list[Path]:
    """(Re)write humanoid_dynamixel.toml and humanoid_can.toml next to humanoid.toml."""
    source = builtin_robot_path("humanoid") if robots_dir is None else robots_dir / "humanoid.toml"
    sim = tomllib.loads(source.read_text())
    out = []
    for name, config, what in (("humanoid_dynamixel", dynamixel_config(sim), DYNAMIXEL_WHAT),
                               ("humanoid_can", can_config(sim), CAN_WHAT)):
        path = source.parent / f"{name}.toml"
        path.write_text(to_toml(config, _HEADER.format(what=what)))
        out.append(path)
    return out


if __name__ == "__main__":
    for p in write_configs():
        print(p)
