"""The node applies the skill model's trained rate limit to every target it writes."""

import json
import shutil

import numpy as np

from insactor.controller.commands import committed_skill_folder
from insactor.controller.skill_model import SkillModel
from insactor.node.policy import BoundSkill
from insactor.sim.standing import standing_qpos

from .conftest import Recording

STEP_RAD = 0.05


def skill_with_step(robot, folder, step_rad):
    """The committed full model with its manifest saying it was trained under `step_rad` a tick."""
    shutil.copytree(committed_skill_folder("full"), folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["max_target_step_rad"] = [step_rad] * len(robot.joints)
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return BoundSkill(SkillModel(folder, robot))


def test_each_written_target_moves_less_than_the_trained_step(make_node, robot, tmp_path):
    log = Recording()
    node, _ = make_node(skill_model=skill_with_step(robot, tmp_path / "model", STEP_RAD), telemetry=log, ddim_steps=2)
    node.run(1.0)
    targets = np.array([m["targets_rad"] for m in log.of("tick")])
    start = standing_qpos(robot)[7:35]
    moves = np.abs(np.diff(np.vstack([start, targets]), axis=0))
    assert moves.max() < STEP_RAD + 1e-5
    assert moves.max() > 0.9 * STEP_RAD
