"""The model manifest is validated before use; every failure names the file and the field."""

import json
import shutil

import pytest

from insactor.errors import ConfigError
from insactor.planners.manifest import load_manifest
from insactor.planners.motion import humanoid_layout
from insactor.sim.state import StateLayout


@pytest.fixture
def model_copy(tiny_model, tmp_path):
    for f in tiny_model.parent.iterdir():
        shutil.copy(f, tmp_path / f.name)
    return tmp_path / tiny_model.name


def edit(path, **fields):
    raw = json.loads(path.read_text())
    raw.update(fields)
    path.write_text(json.dumps(raw))


def test_the_trained_manifest_loads(tiny_model):
    m = load_manifest(tiny_model, humanoid_layout())
    assert (m.state_dim, m.plan_frames, m.fps, m.prediction) == (176, 32, 30.0, "x0")
    assert m.corpus_hash.startswith("sha256:") and m.training.command == "pytest tiny model"


def test_corrupt_json_names_the_file(model_copy):
    model_copy.write_text("{not json")
    with pytest.raises(ConfigError, match=f"{model_copy}: file: not a valid JSON manifest"):
        load_manifest(model_copy)


@pytest.mark.parametrize("field, message", [
    ("corpus_hash", "corpus_hash: missing"),
    ("known_inputs", "known_inputs: expected true .*, got None"),
], ids=["corpus-hash", "known-inputs: a model from before them"])
def test_a_missing_field_is_named(model_copy, field, message):
    raw = json.loads(model_copy.read_text())
    del raw[field]
    model_copy.write_text(json.dumps(raw))
    with pytest.raises(ConfigError, match=message):
        load_manifest(model_copy)


def test_other_robot_layout_is_refused(model_copy):
    with pytest.raises(ConfigError, match="body_names: model is for bodies"):
        load_manifest(model_copy, StateLayout(tuple(f"link{i}" for i in range(13))))


@pytest.mark.parametrize("fields, message", [
    ({"state_dim": 175}, "state_dim: 175 does not fit 13 bodies"),
    ({"text_encoder": "clip-vit-b32"}, "text_encoder: model was trained with 'clip-vit-b32'"),
    ({"known_inputs": False}, "known_inputs: expected true"),
    ({"waypoint_guidance": 0}, "waypoint_guidance: expected a positive number or null, got 0"),
], ids=["state-dim-off-the-bodies", "other-text-encoder", "no-known-inputs", "waypoint-guidance-zero"])
def test_a_field_that_breaks_its_rule_is_refused_naming_it(model_copy, fields, message):
    edit(model_copy, **fields)
    with pytest.raises(ConfigError, match=message):
        load_manifest(model_copy)


def test_changed_onnx_file_is_refused(model_copy):
    onnx = model_copy.parent / "planner.onnx"
    onnx.write_bytes(onnx.read_bytes()[:-1] + b"\0")
    with pytest.raises(ConfigError, match="onnx_sha256: does not match planner.onnx"):
        load_manifest(model_copy)


def test_bad_normalisation_is_refused(model_copy):
    std = json.loads(model_copy.read_text())["feature_std"]
    edit(model_copy, feature_std=[0.0] + std[1:])
    with pytest.raises(ConfigError, match="feature_std: every entry must be > 0"):
        load_manifest(model_copy)


def test_a_manifest_without_waypoint_guidance_guides_goal_plans_like_the_others(model_copy):
    raw = json.loads(model_copy.read_text())
    del raw["waypoint_guidance"]
    model_copy.write_text(json.dumps(raw))
    m = load_manifest(model_copy)
    assert m.goal_guidance == m.guidance
