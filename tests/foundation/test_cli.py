"""The insactor command line as a user runs it: JSON last line, one-line errors, exit codes."""

import json
import os
import subprocess
import sys

import pytest


def _insactor(*args, env=None):
    return subprocess.run([sys.executable, "-m", "insactor.cli", *args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, **(env or {})})


def test_sim_json_is_the_last_line_of_stdout():
    result = _insactor("sim", "--clip", "humanoid3d_walk", "--seconds", "1", "--headless", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["controller"] == "baseline:open-loop-pd:humanoid3d_walk"
    assert summary["ticks"] == 30
    assert summary["control_hz"] == 30.0
    assert summary["missed_deadlines"] is None


def test_control_rate_and_substeps_are_configurable():
    result = _insactor("sim", "--seconds", "1", "--control-hz", "60", "--substeps", "8", "--json")
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert (summary["ticks"], summary["control_hz"], summary["physics_substeps"]) == (60, 60.0, 8)


@pytest.mark.parametrize(
    "args, message",
    [
        (["sim", "--clip", "zombie"], "insactor: error: unknown clip 'zombie'"),
        (["sim", "--seconds", "-1"], "argument --seconds: must be a positive number, got -1"),
        (["sim", "--control-hz", "0"], "argument --control-hz: must be a positive number, got 0"),
        (["sim", "--robot", "missing.toml"], "insactor: error: missing.toml: file: no such file"),
        (["train", "skills", "--threads", "0", "--out", "run"], "argument --threads: must be from 1 to 10000000, got 0"),
    ],
)
def test_bad_input_is_one_line_without_traceback(args, message):
    result = _insactor(*args)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr


def test_malformed_robot_config_names_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot]\nname = 'x'\nmjcf = 'nowhere.xml'\n")
    result = _insactor("sim", "--robot", str(bad))
    assert result.returncode == 2
    assert f"{bad}: robot.mjcf: no such file" in result.stderr


def test_viewer_without_a_display_says_so():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run([sys.executable, "-m", "insactor.cli", "sim", "--viewer", "--seconds", "1"],
                            capture_output=True, text=True, timeout=120, env=env)
    assert result.returncode == 2
    assert "--viewer needs a display" in result.stderr


def test_clips_lists_all_20_with_duration_and_rate():
    result = _insactor("clips", "--json")
    rows = json.loads(result.stdout)
    assert len(rows) == 20
    walk = next(r for r in rows if r["name"] == "humanoid3d_walk")
    assert walk == {"name": "humanoid3d_walk", "frames": 38, "duration_s": 1.233, "fps": 30.0, "source_fps": 30.0,
                    "loop": True}


def test_render_writes_an_mp4_with_one_frame_per_tick(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "walk.mp4"
    result = _insactor("sim", "--seconds", "0.5", "--render", str(out), "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    if summary["render"] is None:
        pytest.skip(f"no offscreen GL on this machine: {result.stderr.strip()}")
    import imageio_ffmpeg

    frames = list(imageio_ffmpeg.read_frames(str(out)))[1:]
    assert len(frames) == 15


def test_render_to_a_missing_folder_is_a_user_error(tmp_path):
    result = _insactor("sim", "--seconds", "0.5", "--render", str(tmp_path / "no" / "x.mp4"))
    assert result.returncode == 2
    assert "does not exist" in result.stderr


def test_a_video_of_two_worlds_puts_them_side_by_side(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    import mujoco

    from insactor.errors import UserError
    from insactor.robot import load_robot
    from insactor.sim.model import build_model
    from insactor.sim.render import VideoWriter

    model = build_model(load_robot())
    try:
        video = VideoWriter([model, model], tmp_path / "two.mp4", fps=30, width=64, height=48)
    except UserError as exc:
        pytest.skip(f"no offscreen GL on this machine: {exc}")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert video.image(data, data).shape == (48, 128, 3)
    video.capture(data, data)
    video.close()
    import imageio_ffmpeg

    assert next(imageio_ffmpeg.read_frames(str(tmp_path / "two.mp4")))["size"] == (128, 48)
