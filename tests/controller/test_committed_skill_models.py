"""The committed skill models load against their robots (the humanoid's and the OP3's), and the 2-hour one is what it says."""

import json

import pytest

from insactor.controller.commands import committed_skill_folder
from insactor.controller.skill_model import SkillModel
from insactor.robot import builtin_robot_path, load_robot

TWO_HOURS_S = 7200.0


@pytest.mark.parametrize("name", ["full", "no-latent", "full-2h"])
def test_committed_skill_model_loads_for_the_builtin_humanoid(name):
    model = SkillModel(committed_skill_folder(name), load_robot())
    assert model.manifest.robot == "deepmimic_humanoid"


def test_two_hour_model_trained_from_scratch_within_two_hours():
    manifest = json.loads((committed_skill_folder("full-2h") / "manifest.json").read_text())
    assert manifest["variant"] == "full"
    assert manifest["training_time_s"] <= TWO_HOURS_S
    assert [r["round"] for r in manifest["training_curve"]] == list(range(26))
    assert manifest["training_curve"][-1]["elapsed_s"] <= TWO_HOURS_S


@pytest.mark.parametrize("variant", ["full", "no-latent"])
@pytest.mark.parametrize("config", ["op3", "op3_dynamixel"])
def test_the_op3s_committed_models_are_the_defaults_of_its_configs_at_its_rate(config, variant):
    op3 = load_robot(builtin_robot_path(config))
    model = SkillModel(committed_skill_folder(variant, op3), op3)
    assert (model.manifest.robot, model.manifest.control_hz, model.manifest.variant) == ("robotis_op3", 62.5, variant)
