"""`insactor sim "INSTRUCTION"` and `insactor deploy` end to end (emulated in-process, and on the
ptys of `insactor emulate` as on a real robot), and their bad input."""

import json
import os
import signal
import subprocess
import sys

import pytest

from insactor.cli import main
from insactor.node.interactive import parse_line
from insactor.node.config import FallRecovery
from insactor.node.messages import Instruction

SIM_FIELDS = {
    "controller", "fell", "fell_at_s", "final_root_xy", "sim_seconds", "wall_seconds", "realtime_factor", "control_hz",
    "physics_substeps", "ticks", "missed_deadlines", "seed", "perturb", "boxes_thrown", "render", "waypoint_error_m",
    "replans", "plan_latency_ms", "policy_latency_us", "loop_late_us", "hal", "safety",
}


def _json(capsys):
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_sim_with_an_instruction_runs_the_node_and_prints_the_issue_fields(capsys):
    assert main(["sim", "a person walks forward", "--waypoint", "1,0", "--seconds", "0.5", "--json"]) == 0
    out = _json(capsys)
    assert SIM_FIELDS <= set(out)
    assert out["controller"] == "skill-cvae:full:full"
    assert (out["ticks"], out["planner_mode"], out["loop_late_us"], out["missed_deadlines"]) == (15, "process", None, None)
    assert out["waypoints_xy"] == [[1.0, 0.0]]
    assert out["plans_installed"] == 1


def test_sim_with_open_loop_pd_runs_the_baseline_in_the_skill_models_place(capsys):
    assert main(["sim", "a person walks forward", "--seconds", "0.5", "--open-loop-pd", "--json"]) == 0
    out = _json(capsys)
    assert (out["controller"], out["ticks"], out["plans_installed"]) == ("baseline:open-loop-pd:plan", 15, 1)


@pytest.mark.parametrize("argv, message", [
    (["sim", "--waypoint", "1,1"], "--waypoint needs an instruction"),
    (["sim", "--recover"], "--recover needs an instruction"),
    (["sim", "walk", "--clip", "humanoid3d_walk"], "--clip and --controller are for following a clip"),
    (["sim", "walk", "--inner-hz", "500"], "--inner-hz must be a whole multiple of the 30 Hz skill rate, got 500"),
    (["sim", "walk", "--realtime", "--spin-ms", "20"], "--spin-ms 20 is more than half the loop period (33.33 ms at 30 Hz)"),
    (["deploy", "walk", "--robot", "configs/robots/humanoid.toml", "--emulate"], "buses: none configured"),
    (["deploy", "walk", "--robot", "configs/robots/humanoid_dynamixel.toml", "--render", "x.mp4"],
     "--render needs --emulate: there is no simulator behind the real robot"),
    (["deploy", "walk", "--robot", "configs/robots/humanoid_dynamixel.toml", "--true-root-state"],
     "--true-root-state needs --emulate: there is no simulator behind the real robot"),
])
def test_bad_node_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.parametrize("robot, bus", [("humanoid_dynamixel", "dynamixel"), ("humanoid_can", "can")])
def test_deploy_emulated_soft_starts_runs_and_ends_damped_and_closed(robot, bus, capsys):
    argv = ["deploy", "a person walks forward", "--robot", f"configs/robots/{robot}.toml", "--emulate", "--arm",
            "--soft-start-s", "0.2", "--seconds", "0.5", "--json"]
    assert main(argv) == 0
    out = _json(capsys)
    assert SIM_FIELDS <= set(out)
    assert (out["buses"], out["soft_start_ticks"], out["ticks"], out["safety"]["state"], out["gantry"]) == ([bus], 7, 15, "closed", True)
    assert out["root_state"] == "estimated"
    assert out["startup"] == {"gain_scale_at_arming": 1.0, "standing_ticks": 0, "standing_error_rad": None}


def test_deploy_emulated_arms_at_the_startup_gain_stands_then_soft_starts_and_reports_it(tmp_path, capsys):
    from insactor.robot import builtin_robot_path

    source = builtin_robot_path("humanoid_dynamixel")
    config = tmp_path / "standing.toml"
    config.write_text(source.read_text().replace('mjcf = "humanoid.xml"', f'mjcf = "{source.parent / "humanoid.xml"}"', 1)
                      .replace("[safety]\n", "[safety]\nstartup_gain_scale = 0.2\nstanding_s = 0.45\n", 1))
    argv = ["deploy", "a person walks forward", "--robot", str(config), "--emulate", "--arm", "--soft-start-s", "0.2",
            "--seconds", "0.5", "--json"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out.strip().splitlines()[-1])
    standing_ticks = 14  # the writes at 0 .. 13 / 30 s, before 0.45 s
    assert (out["startup"]["gain_scale_at_arming"], out["startup"]["standing_ticks"]) == (0.2, standing_ticks)
    assert out["startup"]["standing_error_rad"] < 0.05
    assert (out["soft_start_ticks"], out["ticks"], out["safety"]["state"]) == (7, 15, "closed")
    err = captured.err.splitlines()
    assert "armed at 20% gain: standing over 0.45 s as the gain ramps to full, then soft start over 0.2 s into the first plan pose" in err
    assert any(line.startswith(f"standing: {standing_ticks} ticks into the standing pose, gain 100%, largest joint error") for line in err)


def test_deploy_emulated_can_run_on_the_true_root_state_and_says_so(capsys):
    argv = ["deploy", "a person walks forward", "--robot", "configs/robots/humanoid_dynamixel.toml", "--emulate", "--arm",
            "--soft-start-s", "0.2", "--seconds", "0.5", "--true-root-state", "--json"]
    assert main(argv) == 0
    out = _json(capsys)
    assert (out["root_state"], out["ticks"], out["safety"]["state"]) == ("true (diagnostic)", 15, "closed")


def test_deploy_does_not_arm_without_arm_when_no_one_can_be_asked(capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdin", open(os.devnull))
    argv = ["deploy", "walk", "--robot", "configs/robots/humanoid_dynamixel.toml", "--emulate", "--seconds", "0.5"]
    assert main(argv) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "insactor: error: not armed: pass --arm (stdin is not a terminal, so there is no one to ask)")


def test_ctrl_c_during_deploy_damps_closes_and_reports():
    cmd = [sys.executable, "-m", "insactor.cli", "deploy", "a person walks forward", "--robot",
           "configs/robots/humanoid_dynamixel.toml", "--emulate", "--arm", "--realtime", "--soft-start-s", "0.2",
           "--seconds", "30", "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in proc.stderr:
        if line.startswith("soft start:"):
            break
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    result = json.loads(out.strip().splitlines()[-1])
    assert proc.returncode == 0
    assert result["safe_state"] == "safety layer: stop requested by SIGINT"
    assert result["safety"]["state"] == "closed"
    assert result["ticks"] < 900


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
@pytest.mark.parametrize("instruction", [["a person walks forward"], []], ids=["node", "clip"])
def test_a_stop_signal_ends_a_paced_sim_with_its_summary(instruction, signum):
    cmd = [sys.executable, "-m", "insactor.cli", "sim", *instruction, "--realtime", "--seconds", "30", "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline() if not instruction else proc.stderr.readline()
    assert first.startswith("controller:")
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    result = json.loads(out.strip().splitlines()[-1])
    assert proc.returncode == 0, err
    assert result["stopped_by"] == signum.name
    assert result["sim_seconds"] < 30
    assert "Traceback" not in err


def test_deploy_emulated_a_servo_that_goes_silent_mid_run_ends_with_exit_1_and_the_fault_in_the_summary(monkeypatch, capsys):
    from insactor.hal import rig as rigs
    from insactor.hal.emulators.dynamixel_chain import DynamixelChain
    from insactor.hal.emulators.plant import MujocoPlant

    made, make, step = [], rigs.emulated_rig, MujocoPlant.step
    monkeypatch.setattr(rigs, "emulated_rig", lambda *a, **k: made.append(make(*a, **k)) or made[-1])

    def step_then_silence(plant, substeps=1):
        step(plant, substeps)
        if plant.time_s() >= 1.0:
            for chain in made[0].emulators:
                if isinstance(chain, DynamixelChain) and 3 in chain.servos:
                    chain.remove(3)

    monkeypatch.setattr(MujocoPlant, "step", step_then_silence)
    argv = ["deploy", "a person walks forward", "--robot", "configs/robots/humanoid_dynamixel.toml", "--emulate", "--arm",
            "--soft-start-s", "0.2", "--seconds", "3", "--json"]
    assert main(argv) == 1
    out = _json(capsys)
    assert (out["faulted_in"], out["safety"]["state"]) == ("running", "closed")
    assert "id 3: no status packet" in out["hardware_fault"] and out["safety"]["reason"] == out["hardware_fault"]
    assert out["ticks"] < 90
    assert {s.value("torque_enable") for c in made[0].emulators if isinstance(c, DynamixelChain) for s in c.servos.values()} == {0}


def test_deploy_emulated_a_robot_too_weak_to_stand_falls_and_the_run_ends_damped_and_closed(tmp_path, capsys):
    import re
    import shutil

    from insactor.robot import builtin_robot_path

    source = builtin_robot_path("humanoid_dynamixel")
    (tmp_path / "weak.toml").write_text(re.sub(r"(?m)^kp = .*$", "kp = 1.0", source.read_text()))
    shutil.copy(source.parent / "humanoid.xml", tmp_path / "humanoid.xml")
    argv = ["deploy", "a person walks forward", "--robot", str(tmp_path / "weak.toml"), "--emulate", "--arm",
            "--soft-start-s", "0.2", "--seconds", "5", "--json"]
    assert main(argv) == 0
    out = _json(capsys)
    assert (out["fell"], out["falls"], out["recover"], out["safety"]["state"]) == (True, 1, None, "closed")
    assert out["safe_state"].startswith(f"fell at {out['fell_at_s']:.2f} s")
    assert out["ticks"] == round(out["fell_at_s"] * 30) < 150


def test_recover_is_a_sim_option_that_turns_fall_recovery_on(robot):
    from insactor.cli import build_parser
    from insactor.node.commands import node_config

    parser = build_parser()
    assert node_config(parser.parse_args(["sim", "walk", "--recover"]), robot).recover is FallRecovery.GET_UP
    assert node_config(parser.parse_args(["sim", "walk", "--recover", "reset"]), robot).recover is FallRecovery.RESET
    assert node_config(parser.parse_args(["sim", "walk"]), robot).recover is None
    with pytest.raises(SystemExit):
        parser.parse_args(["deploy", "walk", "--robot", "configs/robots/humanoid_dynamixel.toml", "--recover"])


def test_spin_ms_reaches_the_node_config_of_sim_and_deploy(robot):
    from insactor.cli import build_parser
    from insactor.node.commands import node_config

    parser = build_parser()
    assert node_config(parser.parse_args(["sim", "walk", "--spin-ms", "2"]), robot).spin_ms == 2.0
    deploy = ["deploy", "walk", "--robot", "configs/robots/humanoid_dynamixel.toml", "--spin-ms", "1.5"]
    assert node_config(parser.parse_args(deploy), robot).spin_ms == 1.5


def test_interactive_lines_become_instructions_and_waypoints():
    assert parse_line("walk like a zombie\n") == Instruction("walk like a zombie")
    assert parse_line("wp 2,-1") == Instruction(None, ((2.0, -1.0),), add_waypoints=True)
    assert parse_line("quit") is None
    with pytest.raises(ValueError):
        parse_line("wp 2")


def test_deploy_on_real_buses_checks_every_servo_then_refuses_to_arm_without_an_imu(tmp_path, capsys):
    import tomllib

    from insactor.hal.emulators.dynamixel_chain import robot_chains
    from insactor.hal.hardware_configs import to_toml
    from insactor.robot import builtin_robot_path, load_robot

    source = builtin_robot_path("humanoid_dynamixel")
    chains = robot_chains(load_robot(source))
    raw = tomllib.loads(source.read_text())
    del raw["imu"]
    raw["robot"]["mjcf"] = str(source.parent / "humanoid.xml")
    for name, chain in chains.items():
        raw["buses"][name]["port"] = chain.port
    (tmp_path / "robot.toml").write_text(to_toml(raw, "no IMU"))
    previous = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    for chain in chains.values():
        chain.start()
    try:
        code = main(["deploy", "walk", "--robot", str(tmp_path / "robot.toml")])
    finally:
        for chain in chains.values():
            chain.stop()
        sys.setswitchinterval(previous)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[0] == "connected: 28 servos answered on 2 dynamixel buses (upper, lower)"
    assert err[-1].startswith(f"insactor: error: not armed: {tmp_path / 'robot.toml'} has no [imu] table")


def test_deploy_runs_on_the_ports_of_insactor_emulate_as_on_a_real_robot(tmp_path, capsys):
    config = tmp_path / "emulated.toml"
    proc = subprocess.Popen([sys.executable, "-m", "insactor.cli", "emulate", "dynamixel", "--config-out", str(config)],
                            stdout=subprocess.PIPE, text=True)
    try:
        while not proc.stdout.readline().startswith("ports:"):
            pass
        slack = config.read_text().replace("latency_timer_ms = 1.0", "latency_timer_ms = 16.0")  # an FTDI's default: slack for a loaded machine
        config.write_text(slack.replace("bus_watchdog_ms = 200", "bus_watchdog_ms = 1000"))  # the deploy shares pytest's interpreter
        argv = ["deploy", "a person walks forward", "--robot", str(config), "--arm", "--soft-start-s", "0.2",
                "--seconds", "1", "--json"]
        assert main(argv) == 0
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    out = _json(capsys)
    assert (out["imu"], out["buses"], out["safety"]["state"]) == ("witmotion", ["dynamixel"], "closed")
    assert out["ticks"] == (round(out["fell_at_s"] * 30) if out["fell"] else 30)
    assert out["realtime_factor"] == pytest.approx(1.0, abs=0.1)
