"""The one file hash: "sha256:<hex>", and the manifests' recorded hashes still match their ONNX files."""

import json
from importlib import resources
from pathlib import Path

import pytest

from insactor.hashing import file_sha256, matches_sha256

ABC_SHA256 = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
MODELS = Path(str(resources.files("insactor.models")))


def test_a_files_hash_is_written_with_its_algorithm(tmp_path):
    (tmp_path / "abc").write_bytes(b"abc")
    assert file_sha256(tmp_path / "abc") == "sha256:" + ABC_SHA256


def test_a_recorded_hash_matches_with_or_without_the_prefix_and_another_does_not(tmp_path):
    (tmp_path / "abc").write_bytes(b"abc")
    assert matches_sha256(tmp_path / "abc", "sha256:" + ABC_SHA256) and matches_sha256(tmp_path / "abc", ABC_SHA256)
    assert not matches_sha256(tmp_path / "abc", "sha256:" + "0" * 64)


@pytest.mark.parametrize("manifest", ["skills/full/manifest.json", "skills/no-latent/manifest.json", "skills/full-2h/manifest.json",
                                      "planner/planner.json", "planner_int8/planner.json"])
def test_the_committed_manifests_hashes_match_their_onnx_files(manifest):
    path = MODELS / manifest
    raw = json.loads(path.read_text())
    onnx = path.parent / raw.get("onnx_file", "skill.onnx")
    assert matches_sha256(onnx, raw["onnx_sha256"])
