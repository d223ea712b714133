"""The command lines: JSON structure of a tiny waypoint run, user errors as one line with exit 2."""

import json

import pytest

from insactor.cli import build_parser, main
from insactor.evaluation.commands import waypoint_config
from insactor.evaluation.waypoint import waypoint_specs


def test_eval_waypoint_prints_the_issue_keys_as_json(capsys):
    assert main(["eval", "waypoint", "--episodes", "1", "--seeds", "1", "--workers", "1", "--no-fidelity", "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"success_rate", "fall_rate", "episodes", "variants"} <= set(out)
    assert out["episodes"] == 1 and len(out["variants"]) == 5 and len(out["per_episode"]) == 5
    for row in out["variants"]:
        assert row["success_rate"]["mean"] in (0.0, 1.0) and row["success_rate"]["ci95"] is None
        assert row["episodes"] == 1


@pytest.mark.parametrize("argv, message", [
    (["eval", "instructions", "--texts", "1"], "--texts must be at least 2"),
    (["report", "pyproject.toml"], "argument dir: pyproject.toml is a file, not a folder"),
    (["eval", "waypoint", "--skills", "tests"], "tests: not a skill model folder (no manifest.json)"),
])
def test_bad_values_give_one_line_and_exit_2(capsys, argv, message):
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and err[0].startswith("insactor")


def test_a_bad_number_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "waypoint", "--episodes", "0"])
    assert exc.value.code == 2
    assert "argument --episodes: must be from 1 to 10000000, got 0" in capsys.readouterr().err


@pytest.mark.parametrize("argv, arrive_m, window_s", [
    ([], 0.3, 0.5),
    (["--no-arrive"], None, 0.5),
    (["--arrive-m", "0.2", "--absolute-falls"], 0.2, None),
])
def test_eval_waypoint_node_settings_default_to_the_nodes(argv, arrive_m, window_s):
    config = waypoint_config(build_parser().parse_args(["eval", "waypoint", *argv]))
    assert (config.arrive_m, config.planned_posture_window_s, config.full_skills_folder) == (arrive_m, window_s, None)


def test_eval_waypoint_takes_another_full_skill_model(tmp_path):
    config = waypoint_config(build_parser().parse_args(["eval", "waypoint", "--skills", str(tmp_path)]))
    assert config.full_skills_folder == str(tmp_path)
    assert {s.full_skills_folder for s in waypoint_specs(config)} == {str(tmp_path)}


def test_arriving_and_never_arriving_exclude_each_other(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "waypoint", "--no-arrive", "--arrive-m", "0.2"])
    assert exc.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
