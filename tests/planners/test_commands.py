"""`insactor plan`: JSON summary, plan file, one-line errors."""

import json

import numpy as np

from insactor.cli import main


def test_plan_json_is_the_last_line_with_the_required_keys(tiny_model, capsys, tmp_path):
    rc = main(["plan", "a person walks forward", "--model", str(tiny_model), "--waypoint", "1.5,-0.5", "--json", "--out", str(tmp_path / "p.npz")])
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rc == 0
    assert {"frames", "fps", "final_root_xy", "waypoint_error_m", "latency_ms", "model"} <= set(out)
    assert out["frames"] == 32 and out["final_root_xy"] == [1.5, -0.5] and out["waypoint_error_m"] == 0.0


def test_plan_json_records_the_sampler_steps_taken(tiny_model, capsys):
    main(["plan", "walk", "--model", str(tiny_model), "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["sampler"] == {
        "smooth_inpainting": True, "walk_to_goal": True, "lift_feet_onto_floor": True, "root_from_velocity": True,
        "root_from_feet": True, "heading_from_yaw_rate": True}


def test_plan_file_holds_the_states(tiny_model, tmp_path, capsys):
    main(["plan", "run", "--model", str(tiny_model), "--out", str(tmp_path / "p.npz")])
    with np.load(tmp_path / "p.npz") as data:
        assert data["states"].shape == (32, 176) and float(data["fps"]) == 30.0 and str(data["text"]) == "run"


def test_negative_waypoint_is_given_with_equals(tiny_model, capsys):
    main(["plan", "walk", "--model", str(tiny_model), "--waypoint=-1.5,2", "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["final_root_xy"] == [-1.5, 2.0]


def test_waypoint_error_is_null_without_waypoint(tiny_model, capsys):
    main(["plan", "run", "--model", str(tiny_model), "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["waypoint_error_m"] is None


def test_history_file_is_continued(tiny_model, tmp_path, capsys):
    from insactor.planners.synthetic import posed_clip

    history = posed_clip("walk", 3, 1.0, 0.0, 0.4).states
    np.save(tmp_path / "h.npy", history)
    main(["plan", "walk", "--model", str(tiny_model), "--history", str(tmp_path / "h.npy"), "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["history_frames"] == 3


def test_empty_instruction_is_one_line_exit_2(tiny_model, capsys):
    assert main(["plan", "  ", "--model", str(tiny_model)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("insactor: error: instruction is empty") and err.count("\n") == 1


def test_missing_model_is_one_line_exit_2(tmp_path, capsys):
    assert main(["plan", "walk", "--model", str(tmp_path / "none.json")]) == 2
    assert capsys.readouterr().err == f"insactor: error: {tmp_path / 'none.json'}: file: no such file\n"


def test_bad_waypoint_is_a_usage_error(capsys):
    import pytest

    with pytest.raises(SystemExit) as exc:
        main(["plan", "walk", "--waypoint", "1;2"])
    assert exc.value.code == 2 and "expected X,Y in metres" in capsys.readouterr().err


def test_plan_with_a_robot_retargets_it_and_writes_both(tiny_model, capsys, tmp_path):
    rc = main(["plan", "walk", "--model", str(tiny_model), "--robot", "configs/robots/op3.toml", "--json",
               "--out", str(tmp_path / "p.npz")])
    out = capsys.readouterr().out.strip().splitlines()
    robot = json.loads(out[-1])["robot"]
    assert rc == 0 and out[-2].startswith("robotis_op3: retargeted at scale 0.2454")
    assert robot["name"] == "robotis_op3" and robot["frames"] == 32 and robot["limit_margin_rad_min"] >= 0
    with np.load(tmp_path / "p.npz") as data:
        assert data["states"].shape == (32, 176) and data["robot_states"].shape == (32, 280) and data["robot_qpos"].shape == (32, 27)


def test_plan_without_a_robot_has_no_robot_summary(tiny_model, capsys):
    main(["plan", "walk", "--model", str(tiny_model), "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["robot"] is None


def test_plan_for_a_robot_without_a_retarget_table_is_one_line_exit_2(tiny_model, capsys):
    assert main(["plan", "walk", "--model", str(tiny_model), "--robot", "configs/robots/humanoid.toml"]) == 2
    err = capsys.readouterr().err
    assert "configs/robots/humanoid.toml: the config has no [retarget] table" in err and err.count("\n") == 1
