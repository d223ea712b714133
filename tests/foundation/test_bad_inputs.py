"""Every user-facing command on a table of bad inputs: each is refused before anything runs, with exit
code 2 and one line on stderr that names the option, file or field, and no traceback.

The commands run in this process through `insactor.cli.main`, so an exception that would end the real
command in a traceback fails the test; `test_the_console_script_refuses_without_a_traceback` runs a
sample of the table through the console script itself."""

import subprocess
import sys
from pathlib import Path

import pytest

from insactor.cli import main
from insactor.controller.commands import committed_skill_folder
from insactor.robot import builtin_robot_path

DYNAMIXEL = builtin_robot_path("humanoid_dynamixel").read_text()
CAN = builtin_robot_path("humanoid_can").read_text()
OP3 = builtin_robot_path("op3_dynamixel").read_text().replace(
    'character = "humanoid.toml"', f'character = "{builtin_robot_path("humanoid")}"')
WALK = "a person walks forward"


def _without_first_joint(text: str) -> str:
    """The config without its first `[[joints]]` table."""
    head, _, rest = text.partition("[[joints]]")
    return head + "[[joints]]" + rest.split("[[joints]]", 1)[1]


def _real(text: str) -> str:
    """A config that claims real servos (no software-in-the-loop flag)."""
    return text.replace("software_in_the_loop = true\n", "")


ROBOTS = {
    "no_joint": _without_first_joint(builtin_robot_path("humanoid").read_text()),
    "unknown_key": DYNAMIXEL.replace("[fall]\n", "[fall]\nmax_tilt = 1.0\n", 1),
    "bad_toml": DYNAMIXEL.replace("[fall]", "[fall", 1),
    "two_buses_one_port": _real(DYNAMIXEL).replace('port = "/dev/ttyUSB1"', 'port = "/dev/ttyUSB0"', 1),
    "bus_on_imu_port": _real(DYNAMIXEL).replace('port = "/dev/ttyUSB1"', 'port = "/dev/ttyUSB2"', 1),
    "xm540_beyond_stall": _real(DYNAMIXEL),
    "torque_1e9": CAN.replace("max_torque_nm = ", "max_torque_nm = 1e9 # ", 1),
    "can_id_is_the_master": CAN.replace("id = 1\n", "id = 0\n"),
    "can_id_300": CAN.replace("id = 1\n", "id = 300\n", 1),
    "can_master_is_a_motor": CAN.replace("master_id = 16", "master_id = 1", 1),
    "can_kd_beyond_model": CAN.replace("kd = 20.0", "kd = 2000.0", 1),
    "unknown_servo_model": DYNAMIXEL.replace('model = "XM540-W270"', 'model = "XM999"', 1),
    "safety_unknown_key": DYNAMIXEL.replace("[safety]\n", "[safety]\ntilt = 1.0\n", 1),
    "safety_tilt_zero": DYNAMIXEL.replace("max_tilt_rad = 3.1416", "max_tilt_rad = 0.0", 1),
    "safety_gain_scale_zero": OP3.replace("startup_gain_scale = 0.15", "startup_gain_scale = 0.0", 1),
    "safety_gain_scale_above_one": OP3.replace("startup_gain_scale = 0.15", "startup_gain_scale = 1.5", 1),
    "safety_gain_scale_word": OP3.replace("startup_gain_scale = 0.15", 'startup_gain_scale = "low"', 1),
    "safety_low_gain_without_standing": OP3.replace("standing_s = 3.0", "standing_s = 0.0", 1),
    "safety_standing_negative": OP3.replace("standing_s = 3.0", "standing_s = -3.0", 1),
    "op3_id_253": OP3.replace("id = 19\n", "id = 253\n", 1),
    "op3_id_twice": OP3.replace("id = 19\n", "id = 1\n", 1),
    "op3_baud_250k": OP3.replace("baudrate = 2000000", "baudrate = 250000", 1),
    "op3_joint_the_model_lacks": OP3.replace('body = "head_pan_link"', 'body = "tail_link"', 1),
    "op3_kd_acts_unknown": OP3.replace('kd_acts = "motor"', 'kd_acts = "spring"', 1),
}
"""Robot configs, each with one fault (the key names it)."""

OFFSETS = {
    "offsets_unknown_joint": "[offset_rad]\ntail = 0.01\n",
    "offsets_word": '[offset_rad]\nchest_pitch = "small"\n',
    "offsets_nan": "[offset_rad]\nchest_pitch = nan\n",
    "offsets_out_of_reach": "[offset_rad]\nright_shoulder_pitch = -0.01\n",
    "offsets_unknown_table": "[offset_rad]\nchest_pitch = 0.01\n[gains]\nchest_pitch = 1.0\n",
}
"""Offsets files (`KEY.offsets.toml`), each with one fault, beside a copy of the Dynamixel humanoid (`KEY.toml`)."""

OP3_OFFSETS = {
    "op3_offsets_out_of_reach": "[offset_rad]\nr_sho_pitch = -0.05\n",
}
"""Offsets files beside a copy of the OP3's config, each with one fault."""

YAMLS = {
    "unknown_joint": "offset:\n  chest_pitch: 0.01\n  tail: 0.02\n",
    "word": "offset:\n  chest_pitch: small\n",
    "flow_style": "offset: {chest_pitch: 0.01}\n",
    "no_offset_map": "init_pose_for_offset_tuner:\n  chest_pitch: 0.0\n",
    "out_of_reach": "offset:\n  right_shoulder_pitch: -0.01\n",
}
"""ROBOTIS offset.yaml files (`KEY.yaml`), each with one fault."""


def _mcap_bytes(kind: str) -> bytes:
    magic = b"\x89MCAP0\r\n"
    return {"empty": b"", "magic_only": magic, "garbage": magic + bytes(range(256)) * 8, "text": b"not a log\n"}[kind]


# (id, argv, what the one line must contain); {file} is a regular file, {dir} a folder, {robot:KEY} a
# config of ROBOTS, {offsets:KEY} the Dynamixel humanoid with the offsets file OFFSETS[KEY] ("none":
# without one), {yaml:KEY} a ROBOTIS offset.yaml of YAMLS, {mcap:KIND} a corrupted log.
CASES = [
    # numbers: NaN, infinities, signs, zero, huge, words
    ("sim-seconds-nan", ["sim", "--seconds", "nan"], "--seconds"),
    ("sim-seconds-inf", ["sim", "--seconds", "inf"], "--seconds"),
    ("sim-seconds-zero", ["sim", "--seconds", "0"], "--seconds"),
    ("sim-seconds-huge", ["sim", "--seconds", "1e9"], "--seconds"),
    ("sim-seconds-word", ["sim", "--seconds", "ten"], "--seconds"),
    ("sim-seed-negative", ["sim", "--seed", "-1"], "--seed"),
    ("sim-seed-huge", ["sim", "--seed", str(2**40)], "--seed"),
    ("sim-seed-float", ["sim", "--seed", "1.5"], "--seed"),
    ("sim-control-hz-nan", ["sim", "--control-hz", "nan"], "--control-hz"),
    ("sim-control-hz-negative", ["sim", "--control-hz", "-30"], "--control-hz"),
    ("sim-substeps-zero", ["sim", "--substeps", "0"], "--substeps"),
    ("sim-substeps-huge", ["sim", "--substeps", "100000000000"], "--substeps"),
    ("sim-inner-hz-inf", ["sim", WALK, "--inner-hz", "inf"], "--inner-hz"),
    ("sim-spin-ms-negative", ["sim", WALK, "--spin-ms", "-1"], "--spin-ms"),
    ("sim-spin-ms-nan", ["sim", WALK, "--spin-ms", "nan"], "--spin-ms"),
    ("sim-cpu-absent", ["sim", WALK, "--cpu", "4096"], "--cpu"),
    ("sim-cpu-negative", ["sim", WALK, "--cpu", "-1"], "--cpu"),
    ("deploy-soft-start-nan", ["deploy", WALK, "--robot", "{robot:can_id_300}", "--soft-start-s", "nan"], "--soft-start-s"),
    ("deploy-seconds-negative", ["deploy", WALK, "--robot", "{robot:can_id_300}", "--seconds", "-5"], "--seconds"),
    ("plan-steps-zero", ["plan", WALK, "--steps", "0"], "--steps"),
    ("plan-guidance-nan", ["plan", WALK, "--guidance", "nan"], "--guidance"),
    ("plan-guidance-inf", ["plan", WALK, "--guidance", "-inf"], "--guidance"),
    ("plan-seed-negative", ["plan", WALK, "--seed", "-3"], "--seed"),
    ("bench-plans-zero", ["bench", "--plans", "0"], "--plans"),
    ("bench-headless-nan", ["bench", "--headless-s", "nan"], "--headless-s"),
    ("bench-hal-cycles-negative", ["bench", "--hal-cycles", "-1"], "--hal-cycles"),
    ("eval-tracking-episodes-zero", ["eval", "tracking", "--episodes", "0"], "--episodes"),
    ("eval-tracking-episode-ticks-word", ["eval", "tracking", "--episode-ticks", "many"], "--episode-ticks"),
    ("eval-waypoint-seeds-zero", ["eval", "waypoint", "--seeds", "0"], "--seeds"),
    ("eval-waypoint-arrive-nan", ["eval", "waypoint", "--arrive-m", "nan"], "--arrive-m"),
    ("eval-waypoint-workers-zero", ["eval", "waypoint", "--workers", "0"], "--workers"),
    ("eval-waypoint-unknown-clip", ["eval", "waypoint", "--no-fidelity", "--clips", "humanoid3d_walk", "humanoid3d_moonwalk"],
     "--clips: no held-out captions for humanoid3d_moonwalk"),
    ("eval-instructions-texts-negative", ["eval", "instructions", "--texts", "-2"], "--texts"),
    ("eval-plans-steps-zero", ["eval", "plans", "--steps", "0"], "--steps"),
    ("train-skills-rounds-zero", ["train", "skills", "--out", "{dir}/run", "--rounds", "0"], "--rounds"),
    ("train-skills-kl-nan", ["train", "skills", "--out", "{dir}/run", "--kl-weight", "nan"], "--kl-weight"),
    ("train-skills-threads-zero", ["train", "skills", "--out", "{dir}/run", "--threads", "0"], "--threads"),
    ("train-skills-collect-workers-zero", ["train", "skills", "--out", "{dir}/run", "--collect-workers", "0"], "--collect-workers"),
    ("train-planner-lr-inf", ["train", "planner", "--lr", "inf"], "--lr"),
    ("train-planner-batch-zero", ["train", "planner", "--batch-size", "0"], "--batch-size"),
    ("report-episodes-zero", ["report", "{dir}/report", "--episodes", "0"], "--episodes"),
    # waypoints
    ("sim-waypoint-far", ["sim", WALK, "--waypoint", "1e6,0"], "waypoint"),
    ("sim-waypoint-nan", ["sim", WALK, "--waypoint", "nan,0"], "--waypoint"),
    ("sim-waypoint-one-number", ["sim", WALK, "--waypoint", "3"], "--waypoint"),
    ("sim-waypoint-three-numbers", ["sim", WALK, "--waypoint", "1,2,3"], "--waypoint"),
    ("sim-waypoint-words", ["sim", WALK, "--waypoint", "north,east"], "--waypoint"),
    ("plan-waypoint-far", ["plan", WALK, "--waypoint", "0,-1e5"], "waypoint"),
    ("sim-waypoint-without-instruction", ["sim", "--waypoint", "1,0"], "--waypoint"),
    # instructions
    ("sim-instruction-empty", ["sim", ""], "instruction"),
    ("sim-instruction-blank", ["sim", "   \t "], "instruction"),
    ("sim-instruction-100kb", ["sim", "walk " * 20000], "instruction"),
    ("sim-instruction-emoji", ["sim", "\U0001F6B6\U0001F6B6"], "instruction"),
    ("deploy-instruction-empty", ["deploy", "", "--robot", "{robot:can_id_300}"], "instruction"),
    ("plan-instruction-empty", ["plan", ""], "instruction"),
    # paths
    ("sim-robot-missing", ["sim", "--robot", "{dir}/missing.toml"], "missing.toml"),
    ("sim-robot-folder", ["sim", "--robot", "{dir}"], "a folder, not a robot config"),
    ("sim-robot-bad-toml", ["sim", "--robot", "{robot:bad_toml}"], "bad_toml.toml"),
    ("sim-robot-unknown-key", ["sim", "--robot", "{robot:unknown_key}"], "fall.max_tilt"),
    ("deploy-robot-safety-unknown-key", ["deploy", WALK, "--robot", "{robot:safety_unknown_key}", "--emulate", "--arm"], "safety.tilt"),
    ("deploy-robot-safety-tilt-zero", ["deploy", WALK, "--robot", "{robot:safety_tilt_zero}", "--emulate", "--arm"], "safety.max_tilt_rad"),
    ("deploy-robot-startup-gain-zero", ["deploy", WALK, "--robot", "{robot:safety_gain_scale_zero}", "--emulate", "--arm"],
     "safety_gain_scale_zero.toml: safety.startup_gain_scale: must be > 0, got 0.0"),
    ("deploy-robot-startup-gain-above-one", ["deploy", WALK, "--robot", "{robot:safety_gain_scale_above_one}", "--emulate", "--arm"],
     "safety_gain_scale_above_one.toml: safety.startup_gain_scale: must be <= 1 (a fraction of the joints' kp), got 1.5"),
    ("deploy-robot-startup-gain-word", ["deploy", WALK, "--robot", "{robot:safety_gain_scale_word}", "--emulate", "--arm"],
     "safety_gain_scale_word.toml: safety.startup_gain_scale: expected float, got 'low'"),
    ("deploy-robot-low-gain-without-standing", ["deploy", WALK, "--robot", "{robot:safety_low_gain_without_standing}", "--emulate", "--arm"],
     "safety_low_gain_without_standing.toml: safety.standing_s: must be > 0 to ramp the stiffness up from startup_gain_scale 0.15, got 0"),
    ("sim-robot-standing-negative", ["sim", "--robot", "{robot:safety_standing_negative}"],
     "safety_standing_negative.toml: safety.standing_s: must be >= 0.0, got -3.0"),
    ("sim-robot-joint-missing", ["sim", "--robot", "{robot:no_joint}"], "no_joint.toml"),
    ("sim-render-under-a-file", ["sim", "--render", "{file}/run.mp4"], "--render"),
    ("sim-log-under-a-file", ["sim", WALK, "--log", "{file}/run.mcap"], "--log"),
    ("sim-log-device-full", ["sim", WALK, "--log", "/dev/full", "--seconds", "1"], "--log"),
    ("sim-skills-missing", ["sim", "--controller", "skills", "--skills", "{dir}/none"], "none"),
    ("sim-planner-missing", ["sim", WALK, "--planner-model", "{dir}/none"], "none"),
    ("sim-clip-unknown", ["sim", "--clip", "moonwalk"], "moonwalk"),
    ("plan-out-under-a-file", ["plan", WALK, "--out", "{file}/plan.npz"], "--out"),
    ("plan-history-missing", ["plan", WALK, "--history", "{dir}/none.npy"], "none.npy"),
    ("plan-history-not-numpy", ["plan", WALK, "--history", "{file}"], "--history {file}: not a .npy"),
    ("plan-model-missing", ["plan", WALK, "--model", "{dir}/none"], "none"),
    ("emulate-config-out-under-a-file", ["emulate", "dynamixel", "--config-out", "{file}/emu.toml"], "--config-out"),
    ("emulate-robot-without-dynamixel", ["emulate", "dynamixel", "--robot", str(builtin_robot_path("humanoid"))], "humanoid.toml"),
    ("report-dir-under-a-file", ["report", "{file}/report"], "{file}/report"),
    ("train-skills-out-under-a-file", ["train", "skills", "--out", "{file}/run"], "--out"),
    ("log-summary-missing", ["log", "summary", "{dir}/none.mcap"], "none.mcap"),
    ("log-summary-folder", ["log", "summary", "{dir}"], "{dir}"),
    ("log-summary-empty", ["log", "summary", "{mcap:empty}"], "empty.mcap"),
    ("log-summary-magic-only", ["log", "summary", "{mcap:magic_only}"], "magic_only.mcap"),
    ("log-summary-garbage", ["log", "summary", "{mcap:garbage}"], "garbage.mcap"),
    ("log-summary-text", ["log", "summary", "{mcap:text}"], "text.mcap"),
    # calibration: its options, offsets files, ROBOTIS offset.yaml
    ("calibrate-without-robot", ["calibrate"], "--robot"),
    ("calibrate-seconds-nan", ["calibrate", "--robot", "{robot:can_id_300}", "--seconds", "nan"], "--seconds"),
    ("calibrate-pose-unknown", ["calibrate", "--robot", "{robot:can_id_300}", "--pose", "sitting"], "--pose"),
    ("calibrate-robot-missing", ["calibrate", "--robot", "{dir}/missing.toml"], "missing.toml"),
    ("calibrate-can-robot", ["calibrate", "--robot", "{robot:can_id_300}", "--seconds", "1"], "Dynamixel buses only"),
    ("calibrate-no-terminal", ["calibrate", "--robot", "{offsets:none}"], "--seconds"),
    ("calibrate-seconds-with-import", ["calibrate", "--robot", "{offsets:none}", "--import-robotis", "{yaml:word}", "--seconds", "1"],
     "--seconds"),
    ("calibrate-export-under-a-file", ["calibrate", "--robot", "{offsets:none}", "--export-robotis", "{file}/offset.yaml"],
     "--export-robotis"),
    ("calibrate-offsets-unknown-joint", ["calibrate", "--robot", "{offsets:offsets_unknown_joint}"], "offsets_unknown_joint.offsets.toml: offset_rad.tail"),
    ("calibrate-offsets-word", ["calibrate", "--robot", "{offsets:offsets_word}"], "offset_rad.chest_pitch: expected float, got 'small'"),
    ("sim-offsets-nan", ["sim", "--robot", "{offsets:offsets_nan}"], "offset_rad.chest_pitch: must be finite"),
    ("calibrate-offsets-out-of-reach", ["calibrate", "--robot", "{offsets:offsets_out_of_reach}", "--seconds", "1"],
     "offsets_out_of_reach.offsets.toml: offset_rad.right_shoulder_pitch: -0.01 is out of the servo's reach"),
    ("deploy-offsets-out-of-reach", ["deploy", WALK, "--robot", "{offsets:offsets_out_of_reach}", "--emulate", "--arm"],
     "offset_rad.right_shoulder_pitch"),
    ("calibrate-offsets-unknown-table", ["calibrate", "--robot", "{offsets:offsets_unknown_table}"], "offsets.toml: gains"),
    ("calibrate-import-missing", ["calibrate", "--robot", "{offsets:none}", "--import-robotis", "{dir}/none.yaml"], "none.yaml"),
    ("calibrate-import-unknown-joint", ["calibrate", "--robot", "{offsets:none}", "--import-robotis", "{yaml:unknown_joint}"],
     "unknown_joint.yaml: offset.tail"),
    ("calibrate-import-word", ["calibrate", "--robot", "{offsets:none}", "--import-robotis", "{yaml:word}"],
     "word.yaml: offset.chest_pitch: expected a number (rad), got 'small'"),
    ("calibrate-import-flow-style", ["calibrate", "--robot", "{offsets:none}", "--import-robotis", "{yaml:flow_style}"],
     "flow_style.yaml: line 1"),
    ("calibrate-import-no-offset-map", ["calibrate", "--robot", "{offsets:none}", "--import-robotis", "{yaml:no_offset_map}"],
     "no_offset_map.yaml: offset: missing"),
    ("calibrate-import-out-of-reach", ["calibrate", "--robot", "{offsets:none}", "--import-robotis", "{yaml:out_of_reach}"],
     "out_of_reach.yaml: offset.right_shoulder_pitch: -0.01 is out of the servo's reach"),
    # robot configs that must never arm
    ("deploy-two-buses-one-port", ["deploy", WALK, "--robot", "{robot:two_buses_one_port}"], "buses.lower.port"),
    ("deploy-bus-on-the-imu-port", ["deploy", WALK, "--robot", "{robot:bus_on_imu_port}"], "buses.lower.port"),
    ("deploy-servo-beyond-stall", ["deploy", WALK, "--robot", "{robot:xm540_beyond_stall}"], "max_torque_nm"),
    ("deploy-can-torque-1e9", ["deploy", WALK, "--robot", "{robot:torque_1e9}", "--emulate"], "max_torque_nm"),
    ("deploy-unknown-servo", ["deploy", WALK, "--robot", "{robot:unknown_servo_model}", "--emulate"], "hardware.model"),
    ("deploy-can-id-is-the-master", ["deploy", WALK, "--robot", "{robot:can_id_is_the_master}", "--emulate"], "is the bus's master_id"),
    ("deploy-can-id-300", ["deploy", WALK, "--robot", "{robot:can_id_300}", "--emulate"], "joints[0].id: 300"),
    ("deploy-can-master-is-a-motor", ["deploy", WALK, "--robot", "{robot:can_master_is_a_motor}", "--emulate"], "master_id"),
    ("eval-waypoint-op3-with-fidelity", ["eval", "waypoint", "--robot", str(builtin_robot_path("op3")), "--episodes", "1"],
     "pass --no-fidelity"),
    ("eval-waypoint-op3-with-the-humanoids-skills", ["eval", "waypoint", "--robot", str(builtin_robot_path("op3")), "--no-fidelity",
                                                     "--skills", str(committed_skill_folder("full"))],
     "joint_names: the model was trained for other joints"),
    ("deploy-op3-id-253", ["deploy", WALK, "--robot", "{robot:op3_id_253}", "--emulate", "--arm"], "joints[0].id"),
    ("deploy-op3-id-twice", ["deploy", WALK, "--robot", "{robot:op3_id_twice}", "--emulate", "--arm"], "id 1 used twice"),
    ("emulate-op3-baud-250k", ["emulate", "dynamixel", "--robot", "{robot:op3_baud_250k}"], "buses.main.baudrate"),
    ("sim-op3-joint-the-model-lacks", ["sim", "--robot", "{robot:op3_joint_the_model_lacks}", "--clip", "humanoid3d_walk"],
     "joints[0].body: no body 'tail_link'"),
    ("sim-op3-kd-acts-unknown", ["sim", "--robot", "{robot:op3_kd_acts_unknown}"], "robot.kd_acts"),
    ("emulate-op3-offsets-out-of-reach", ["emulate", "dynamixel", "--robot", "{offsets:op3_offsets_out_of_reach}"],
     "op3_offsets_out_of_reach.offsets.toml: offset_rad.r_sho_pitch"),
    ("deploy-can-kd-beyond-model", ["deploy", WALK, "--robot", "{robot:can_kd_beyond_model}", "--emulate"], "kd"),
    ("deploy-sil-on-real-ports", ["deploy", WALK, "--robot", str(builtin_robot_path("humanoid_can"))], "software_in_the_loop"),
    ("deploy-robot-without-buses", ["deploy", WALK, "--robot", str(builtin_robot_path("humanoid")), "--emulate"], "humanoid.toml"),
    # options that do not go together, and unknown ones
    ("sim-clip-with-instruction", ["sim", WALK, "--clip", "humanoid3d_walk"], "--clip"),
    ("sim-realtime-and-headless", ["sim", "--realtime", "--headless"], "--headless"),
    ("sim-unknown-option", ["sim", "--speed", "2"], "--speed"),
    ("deploy-without-robot", ["deploy", WALK], "--robot"),
    ("unknown-command", ["fly"], "fly"),
]


@pytest.fixture
def inputs(tmp_path):
    """The values of the table's placeholders, made in tmp_path."""
    values = {"file": tmp_path / "a_file", "dir": tmp_path}
    values["file"].write_text("not a folder\n")
    for key, text in ROBOTS.items():
        path = tmp_path / f"{key}.toml"
        path.write_text(text)
        values[f"robot:{key}"] = path
    for key, text in {**OFFSETS, "none": None}.items():
        (tmp_path / f"{key}.toml").write_text(DYNAMIXEL)
        if text is not None:
            (tmp_path / f"{key}.offsets.toml").write_text(text)
        values[f"offsets:{key}"] = tmp_path / f"{key}.toml"
    for key, text in OP3_OFFSETS.items():
        (tmp_path / f"{key}.toml").write_text(OP3)
        (tmp_path / f"{key}.offsets.toml").write_text(text)
        values[f"offsets:{key}"] = tmp_path / f"{key}.toml"
    for key, text in YAMLS.items():
        (tmp_path / f"{key}.yaml").write_text(text)
        values[f"yaml:{key}"] = tmp_path / f"{key}.yaml"
    for kind in ("empty", "magic_only", "garbage", "text"):
        path = tmp_path / f"{kind}.mcap"
        path.write_bytes(_mcap_bytes(kind))
        values[f"mcap:{kind}"] = path
    (tmp_path / "humanoid.xml").symlink_to(Path(builtin_robot_path("humanoid")).parent / "humanoid.xml")
    return values


def _fill(text: str, values: dict) -> str:
    for key, value in values.items():
        text = text.replace("{" + key + "}", str(value))
    return text


def _run(argv, capsys):
    """(exit code, stderr) of `insactor ARGV`, in this process."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr().err


@pytest.mark.parametrize("argv, names", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_refused_in_one_line_with_exit_2(inputs, capsys, argv, names):
    code, err = _run([_fill(a, inputs) for a in argv], capsys)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("insactor"), err
    assert _fill(names, inputs) in lines[0]


def test_the_table_covers_every_command():
    commands = {c[1][0] if c[1][0] not in ("eval", "train", "log") else " ".join(c[1][:2]) for c in CASES}
    assert commands >= {"sim", "deploy", "plan", "bench", "report", "emulate", "calibrate", "log summary", "eval tracking",
                        "eval waypoint", "eval instructions", "eval plans", "train skills", "train planner"}


@pytest.mark.parametrize("case", ["sim-seed-negative", "sim-instruction-empty", "log-summary-garbage",
                                  "deploy-can-id-300", "sim-log-device-full"])
def test_the_console_script_refuses_without_a_traceback(inputs, case):
    argv = [_fill(a, inputs) for a in next(c[1] for c in CASES if c[0] == case)]
    result = subprocess.run([sys.executable, "-m", "insactor.cli", *argv], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
