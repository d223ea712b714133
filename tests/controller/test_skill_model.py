"""Skill model export and run time: ONNX + manifest, validated before use, same outputs as torch."""

import json
import shutil

import numpy as np
import pytest

from insactor.controller.skill_model import SkillModel
from insactor.errors import UserError
from insactor.robot import load_robot


def test_exported_model_gives_torchs_targets(tiny_skill):
    import torch

    trainer, folder = tiny_skill
    model = SkillModel(folder, load_robot())
    rng = np.random.default_rng(0)
    sizes = trainer.skill.sizes
    cur = rng.normal(size=(3, sizes.current)).astype(np.float32)
    tgt = rng.normal(size=(3, sizes.target)).astype(np.float32)
    with torch.no_grad():
        expected, _ = trainer.skill(torch.tensor(cur), torch.tensor(tgt), sample=False)
    np.testing.assert_allclose(model.act(cur, tgt), expected.numpy(), atol=1e-4)


def test_manifest_records_the_training(tiny_skill):
    _, folder = tiny_skill
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["variant"] == "full"
    assert manifest["kl_weight"] == 0.01
    assert manifest["clips"] == ["humanoid3d_walk"]
    assert manifest["training_command"] == "insactor train skills --test"
    assert len(manifest["training_data_hash"]) == 64
    assert len(manifest["training_curve"]) == 1


def test_corrupt_onnx_is_refused(tiny_skill, tmp_path):
    _, folder = tiny_skill
    copy = tmp_path / "model"
    shutil.copytree(folder, copy)
    (copy / "skill.onnx").write_bytes(b"not a graph")
    with pytest.raises(UserError, match=r"skill\.onnx: corrupt or replaced"):
        SkillModel(copy, load_robot())


def test_control_rate_mismatch_is_refused(tiny_skill, tmp_path):
    _, folder = tiny_skill
    copy = tmp_path / "model"
    shutil.copytree(folder, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["control_hz"] = 60.0
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(UserError, match=r"manifest\.json: control_hz: the model runs at 60\.0 Hz"):
        SkillModel(copy, load_robot())


def test_folder_without_manifest_is_refused(tmp_path):
    with pytest.raises(UserError, match="not a skill model folder"):
        SkillModel(tmp_path, load_robot())


def test_training_resumes_from_its_checkpoint(tiny_skill):
    from insactor.controller.training.train_skills import train

    trainer, _ = tiny_skill
    config = trainer.config.__class__(**{**trainer.config.__dict__, "rounds": 2})
    resumed = train(config, trainer.out_dir, resume=True, log=lambda m: None)
    assert resumed.round == 2
    assert [h["round"] for h in resumed.history] == [0, 1]


def test_training_resumes_without_the_replay_buffer(tiny_skill, tmp_path):
    from insactor.controller.training.train_skills import train

    import torch

    trainer, _ = tiny_skill
    shutil.copy(trainer.out_dir / "checkpoint.pt", tmp_path / "checkpoint.pt")
    done = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["round"]
    config = trainer.config.__class__(**{**trainer.config.__dict__, "rounds": done + 1})
    resumed = train(config, tmp_path, resume=True, log=lambda m: None)
    assert resumed.round == done + 1
    assert len(resumed.buffer) == config.worlds * config.ticks_per_round


def test_a_replay_buffer_of_an_older_format_is_dropped_with_a_message(tiny_skill, tmp_path):
    from insactor.controller.training.train_skills import train

    import torch

    trainer, _ = tiny_skill
    shutil.copy(trainer.out_dir / "checkpoint.pt", tmp_path / "checkpoint.pt")
    old = {f: getattr(trainer.buffer, f) for f in trainer.buffer.__dataclass_fields__ if f != "last_targets"}
    np.savez(tmp_path / "replay.npz", **old)
    done = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["round"]
    config = trainer.config.__class__(**{**trainer.config.__dict__, "rounds": done + 1})
    messages = []
    resumed = train(config, tmp_path, resume=True, log=messages.append)
    assert any("lacks last_targets (an older format)" in m for m in messages)
    assert len(resumed.buffer) == config.worlds * config.ticks_per_round
