"""Training: ONNX export equals torch, resume continues exactly, torchrun with two gloo processes."""

import json
import os
import socket
import subprocess
import sys
import dataclasses

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from insactor.planners.config import DenoiserConfig, TrainConfig  # noqa: E402
from insactor.planners.denoiser import Denoiser, export_onnx  # noqa: E402


torch.set_num_threads(1)
TINY_FRAMES = 32


def test_onnx_export_matches_torch(tmp_path):
    import onnxruntime as ort

    torch.manual_seed(0)
    model = Denoiser(DenoiserConfig(feature_dim=176, plan_frames=TINY_FRAMES, width=32, layers=2, heads=2)).eval()
    export_onnx(model, str(tmp_path / "m.onnx"))
    x = torch.randn(3, TINY_FRAMES, 176)
    t = torch.tensor([0, 500, 999])
    text = torch.randn(3, 256)
    known = torch.randn(3, TINY_FRAMES, 176)
    mask = (torch.rand(3, TINY_FRAMES, 176) < 0.3).float()
    with torch.no_grad():
        want = model(x, t, text, known, mask).numpy()
    session = ort.InferenceSession(str(tmp_path / "m.onnx"), providers=["CPUExecutionProvider"])
    feeds = {"x_t": x.numpy(), "t": t.numpy(), "text": text.numpy(), "known": known.numpy(), "mask": mask.numpy()}
    got = session.run(None, feeds)[0]
    assert np.abs(got - want).max() < 1e-4


def test_frame_difference_loss_ignores_a_constant_offset_and_counts_jitter():
    from insactor.planners.train import frame_difference_loss

    x0 = torch.zeros(1, 4, 2)
    offset = x0 + 0.5
    jitter = torch.tensor([[[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [1.0, 0.0]]])
    assert float(frame_difference_loss(offset, x0)) == 0.0
    assert float(frame_difference_loss(jitter, x0)) == 0.5


def test_direct_x0_output_does_not_pass_the_noisy_input_through():
    torch.manual_seed(0)
    cfg = DenoiserConfig(feature_dim=176, plan_frames=TINY_FRAMES, width=32, layers=2, heads=2)
    model = Denoiser(cfg).eval()
    torch.nn.init.zeros_(model.out.weight)
    torch.nn.init.zeros_(model.out.bias)
    x = torch.randn(1, TINY_FRAMES, 176)
    t = torch.tensor([0])
    unknown = (torch.zeros_like(x), torch.zeros_like(x))
    with torch.no_grad():
        assert float(model(x, t, torch.zeros(1, 256), *unknown).abs().max()) == 0.0
        skip = Denoiser(dataclasses.replace(cfg, skip=True)).eval()
        skip.load_state_dict(model.state_dict())
        assert torch.allclose(skip(x, t, torch.zeros(1, 256), *unknown), x * float(skip.skip[0]))


def test_resumed_run_equals_an_uninterrupted_one(tmp_path, tiny_config):
    from insactor.planners.train import CHECKPOINT_NAME, train

    train(tiny_config(tmp_path / "a", steps=40, stop_at_step=20), "a")
    train(tiny_config(tmp_path / "a", steps=40, resume=True), "a")
    train(tiny_config(tmp_path / "b", steps=40), "b")
    a = torch.load(tmp_path / "a" / "ckpt" / CHECKPOINT_NAME, weights_only=False)
    b = torch.load(tmp_path / "b" / "ckpt" / CHECKPOINT_NAME, weights_only=False)
    assert a["step"] == b["step"] == 40
    assert all(torch.equal(a["model"][k], b["model"][k]) for k in b["model"])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_process_torchrun_trains_and_exports(tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_addr", "127.0.0.1", "--master_port", str(free_port()),
        "-m", "insactor.cli", "train", "planner", "--data", "synthetic", "--steps", "12",
        "--plan-frames", str(TINY_FRAMES), "--width", "32", "--layers", "1", "--heads", "2", "--batch-size", "4",
        "--out", str(tmp_path / "model"), "--checkpoint-dir", str(tmp_path / "ckpt"),
    ]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    manifest = json.loads((tmp_path / "model" / "planner.json").read_text())
    assert (manifest["training"]["world_size"], manifest["training"]["steps"]) == (2, 12)


def test_the_weights_of_an_exported_model_read_back_from_its_onnx_file(tmp_path, tiny_config):
    from insactor.planners.denoiser import weights_from_onnx
    from insactor.planners.train import CHECKPOINT_NAME, train

    manifest = train(tiny_config(tmp_path, steps=10), "pytest")
    ema = torch.load(tmp_path / "ckpt" / CHECKPOINT_NAME, weights_only=False)["ema"]
    recovered = weights_from_onnx(str(manifest.parent / "planner.onnx"))
    assert set(recovered) == set(ema)
    assert all(torch.equal(recovered[k], ema[k]) for k in ema)


def test_init_from_an_onnx_file_that_is_not_one_names_it(tmp_path, tiny_config):
    from insactor.errors import UserError
    from insactor.planners.denoiser import Denoiser
    from insactor.planners.train import init_weights

    bad = tmp_path / "planner.onnx"
    bad.write_bytes(b"not onnx")
    with pytest.raises(UserError, match="planner.onnx: not a planner ONNX file"):
        init_weights(Denoiser(tiny_config(tmp_path).model), bad)


def test_init_from_an_onnx_file_of_another_model_names_what_is_missing(tmp_path, tiny_config):
    import onnx
    from onnx import TensorProto, helper

    from insactor.errors import UserError
    from insactor.planners.denoiser import Denoiser
    from insactor.planners.train import init_weights

    graph = helper.make_graph([helper.make_node("Relu", ["x"], ["y"], name="/act/Relu")], "other",
                              [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    other = tmp_path / "other.onnx"
    onnx.save(helper.make_model(graph), other)
    with pytest.raises(UserError, match=r"other.onnx: no planner input layer \(inp.weight\) in it"):
        init_weights(Denoiser(tiny_config(tmp_path).model), other)
