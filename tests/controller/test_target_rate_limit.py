"""The skill model's trained rate limit: the same bound as the safety layer's, smooth, applied in
training, in collection and at run time."""

import json
import shutil

import numpy as np
import pytest

from insactor.controller.skill_model import SkillModel
from insactor.controller.target_rate_limit import soft_rate_limit
from insactor.errors import UserError
from insactor.robot import load_robot

STEP = np.array([0.5, 0.2])


def test_a_large_request_moves_less_than_one_step():
    out = soft_rate_limit(np.array([3.0, -3.0]), np.zeros(2), STEP)
    assert np.all(np.abs(out) < STEP)
    assert np.all(np.abs(out) > 0.99 * STEP)


def test_a_small_request_passes_almost_unchanged():
    raw = np.array([0.01, -0.004])
    np.testing.assert_allclose(soft_rate_limit(raw, np.zeros(2), STEP), raw, rtol=1e-3)


def test_the_step_is_the_robots_max_velocity_times_the_control_period():
    robot = load_robot()
    step = robot.max_target_step_rad
    assert step[0] == robot.joints[0].max_velocity_rad_s / robot.control_hz
    assert len(step) == len(robot.joints)


def test_the_manifest_records_the_robots_step(tiny_skill):
    _, folder = tiny_skill
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["max_target_step_rad"] == list(load_robot().max_target_step_rad)


def test_the_model_limits_its_targets_from_the_last_ones(tiny_skill):
    _, folder = tiny_skill
    robot = load_robot()
    model = SkillModel(folder, robot)
    last = np.zeros(len(robot.joints))
    out = model.limit(last + 5.0, last)
    assert np.all(out < np.array(robot.max_target_step_rad))
    assert np.all(out > 0.99 * np.array(robot.max_target_step_rad))


def test_a_model_trained_without_a_limit_passes_its_targets_through(tiny_skill, tmp_path):
    _, folder = tiny_skill
    copy = tmp_path / "model"
    shutil.copytree(folder, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    del manifest["max_target_step_rad"]
    (copy / "manifest.json").write_text(json.dumps(manifest))
    model = SkillModel(copy, load_robot())
    raw = np.full(28, 2.0)
    assert model.limit(raw, np.zeros(28)) is raw


def test_a_step_list_of_the_wrong_length_is_refused(tiny_skill, tmp_path):
    _, folder = tiny_skill
    copy = tmp_path / "model"
    shutil.copytree(folder, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["max_target_step_rad"] = [0.3, 0.3]
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(UserError, match=r"manifest\.json: max_target_step_rad: expected 28 positive numbers"):
        SkillModel(copy, load_robot())


def test_training_limits_as_the_run_time_does(tiny_skill):
    import torch

    trainer, _ = tiny_skill
    rng = np.random.default_rng(0)
    raw, last = rng.normal(size=(2, 4, 28))
    expected = soft_rate_limit(raw, last, np.array(trainer.robot.max_target_step_rad))
    got = trainer.limit(torch.tensor(raw, dtype=torch.float32), torch.tensor(last, dtype=torch.float32))
    np.testing.assert_allclose(got.numpy(), expected, atol=1e-5)


def test_collected_targets_move_less_than_a_step_from_the_last_applied(tiny_skill):
    trainer, _ = tiny_skill
    buf = trainer.buffer
    step = np.array(trainer.robot.max_target_step_rad)
    assert np.all(np.abs(buf.targets - buf.last_targets) < step)
    same_episode = buf.episode[1:] == buf.episode[:-1]
    np.testing.assert_array_equal(buf.last_targets[1:][same_episode], buf.targets[:-1][same_episode])


def test_an_episode_starts_from_its_reset_pose(tiny_skill):
    trainer, _ = tiny_skill
    buf = trainer.buffer
    first = np.r_[True, buf.episode[1:] != buf.episode[:-1]]
    refs = trainer.refs
    expected = np.stack([refs[r].qpos[f, 7:35] for r, f in zip(buf.ref_id[first], buf.frame[first])])
    np.testing.assert_allclose(buf.last_targets[first], expected)
