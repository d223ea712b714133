"""`insactor quantize planner`: an int8 copy of a trained planner that loads and plans like the float one."""

import json

import numpy as np
import pytest

from insactor.errors import ConfigError, UserError
from insactor.hashing import file_sha256
from insactor.onnx_session import open_session
from insactor.cli import main
from insactor.planners.manifest import load_manifest
from insactor.planners.quantize import quantize_planner
from insactor.planners.sampler import Planner, PlanRequest

onnx = pytest.importorskip("onnx")


@pytest.fixture(scope="module")
def int8_model(tiny_model, tmp_path_factory):
    return quantize_planner(tiny_model, tmp_path_factory.mktemp("int8"), "pytest quantize")


def test_the_int8_manifest_records_its_source_and_command(tiny_model, int8_model):
    source, quantized = load_manifest(tiny_model), load_manifest(int8_model)
    assert quantized.quantization.weights == "int8" and quantized.quantization.command == "pytest quantize"
    assert quantized.quantization.source_onnx_sha256 == source.onnx_sha256
    assert quantized.onnx_sha256 == file_sha256(int8_model.parent / quantized.onnx_file) != source.onnx_sha256
    assert quantized.feature_mean == source.feature_mean and quantized.training == source.training


def products_with_a_weight(path, ops):
    """Names of the nodes of `ops` whose first or second input is an initializer (a weight)."""
    graph = onnx.load(path).graph
    weights = {i.name for i in graph.initializer}
    return [n.name for n in graph.node if n.op_type in ops and any(name in weights for name in n.input[:2])]


def test_every_product_with_a_weight_but_the_output_layer_becomes_an_integer_one(tiny_model, int8_model):
    float_products = products_with_a_weight(tiny_model.parent / "planner.onnx", ("MatMul", "Gemm"))
    assert len(float_products) > 1 and "/out/MatMul" in float_products
    assert len(products_with_a_weight(int8_model.parent / "planner.onnx", ("MatMulInteger",))) == len(float_products) - 1
    assert products_with_a_weight(int8_model.parent / "planner.onnx", ("MatMul", "Gemm")) == ["/out/MatMul"]


def test_the_int8_denoiser_computes_the_float_ones_function(tiny_model, int8_model):
    rng = np.random.default_rng(0)
    manifest = load_manifest(tiny_model)
    shape = (2, manifest.plan_frames, manifest.state_dim)

    def feeds():
        return {"x_t": rng.standard_normal(shape).astype(np.float32), "t": np.array([100, 700]),
                "text": rng.standard_normal((2, manifest.text_dim)).astype(np.float32) * 0.1,
                "known": np.zeros(shape, np.float32), "mask": np.zeros(shape, np.float32)}

    exact, int8 = (open_session(m.parent / "planner.onnx", 1) for m in (tiny_model, int8_model))
    inputs, other_inputs = feeds(), feeds()
    expected = exact.run(None, inputs)[0]
    quantization_error = np.sqrt(np.mean((int8.run(None, inputs)[0] - expected) ** 2))
    other_input_change = np.sqrt(np.mean((exact.run(None, other_inputs)[0] - expected) ** 2))
    assert quantization_error < 0.5 * other_input_change


def test_the_int8_planner_plans_to_the_waypoint(int8_model):
    plan = Planner(int8_model).plan(PlanRequest("a person walks forward", waypoints_xy=((1.5, -0.5),)))
    assert plan.final_root_xy == (1.5, -0.5) and np.isfinite(plan.states).all()


def test_a_quantized_model_is_not_quantized_again(int8_model, tmp_path):
    with pytest.raises(UserError, match="already quantized"):
        quantize_planner(int8_model, tmp_path, "again")


def test_the_source_folder_is_not_overwritten(tiny_model):
    with pytest.raises(UserError, match="is the source model's folder"):
        quantize_planner(tiny_model, tiny_model.parent, "in place")


def test_a_quantization_record_that_is_not_an_object_is_refused(int8_model, tmp_path):
    raw = json.loads(int8_model.read_text())
    raw["quantization"] = "int8"
    (tmp_path / "planner.json").write_text(json.dumps(raw))
    with pytest.raises(ConfigError, match="quantization: expected null or an object"):
        load_manifest(tmp_path / "planner.json", check_onnx=False)


def test_the_command_writes_the_int8_folder(tiny_model, tmp_path, capsys):
    rc = main(["quantize", "planner", "--model", str(tiny_model.parent), "--out", str(tmp_path / "q")])
    assert rc == 0 and f"int8 planner written to {tmp_path / 'q'}" in capsys.readouterr().out
    assert load_manifest(tmp_path / "q" / "planner.json").quantization.command.startswith("insactor quantize planner --model")


def test_the_latency_benchmark_times_the_float_model_as_baseline_in_the_same_run(tiny_model, int8_model):
    from insactor.evaluation.bench_planner import planner_latency

    result = planner_latency(int8_model, plans=3, steps=(2,), baseline=tiny_model)
    row = result["ddim_steps"]["2"]
    assert (result["weights"], result["baseline_model"]) == ("int8", str(tiny_model))
    assert row["plans"] == 3 and {"p50_ms", "p99_ms", "without_waypoint"} <= set(row["baseline"])
    ratios = row["p50_ratio_to_baseline"]
    assert ratios["waypoint"] == pytest.approx(row["p50_ms"] / row["baseline"]["p50_ms"], abs=0.01)
    assert ratios["without_waypoint"] == pytest.approx(row["without_waypoint"]["p50_ms"] / row["baseline"]["without_waypoint"]["p50_ms"], abs=0.01)


def test_the_committed_int8_planner_is_the_committed_float_planners_copy():
    from insactor.planners.sampler import DEFAULT_MODEL_DIR

    float_manifest = load_manifest(DEFAULT_MODEL_DIR / "planner.json")
    int8_manifest = load_manifest(DEFAULT_MODEL_DIR.parent / "planner_int8" / "planner.json")
    assert int8_manifest.quantization.source_onnx_sha256 == float_manifest.onnx_sha256
    assert int8_manifest.quantization.command == "insactor quantize planner --out models/planner_int8"


def test_a_plan_says_it_came_from_int8_weights(int8_model, capsys):
    main(["plan", "walk", "--model", str(int8_model), "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["model"].endswith("30 steps, int8 weights)")


def test_training_refuses_to_start_from_int8_weights(tiny_config, int8_model, tmp_path):
    pytest.importorskip("torch")
    from insactor.planners.denoiser import Denoiser
    from insactor.planners.train import init_weights

    with pytest.raises(UserError, match="its weights are quantized .* start from the float32 model it came from"):
        init_weights(Denoiser(tiny_config(tmp_path).model), int8_model.parent / "planner.onnx")


def test_a_model_without_the_output_layer_to_keep_is_refused(tiny_model, tmp_path):
    from onnx import TensorProto, helper

    graph = helper.make_graph([helper.make_node("Relu", ["x"], ["y"], name="/act/Relu")], "other",
                              [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [1])])
    onnx.save(helper.make_model(graph), tmp_path / "planner.onnx")
    raw = json.loads(tiny_model.read_text())
    raw["onnx_sha256"] = file_sha256(tmp_path / "planner.onnx")
    (tmp_path / "planner.json").write_text(json.dumps(raw))
    with pytest.raises(ConfigError, match=r"planner.onnx: graph: no node /out/MatMul"):
        quantize_planner(tmp_path / "planner.json", tmp_path / "q", "other graph")
