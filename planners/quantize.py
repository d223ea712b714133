"""Int8 weights for a trained planner: `insactor quantize planner`.

onnxruntime's dynamic quantization of the denoiser's products with a weight (its input layer, the
transformer's linear layers, the layers of the condition token): weights int8 with one scale per
tensor, activations quantized to uint8 when the model runs, one scale per tensor and call. The
output layer stays float32 (`FLOAT_NODES`): on the committed model's own DDIM inputs, quantizing it
too doubled the error of the predicted x0 (7.0% of its rms against 3.0%) for about 3% of the
network's arithmetic. The attention products (two activations) stay float32 as well. The
result is a model folder like the trained one (same manifest, the new ONNX file's sha256, and a
`quantization` record with the source file's sha256 and the command), so everything that takes a
planner folder takes it. Quantizing needs the `onnx` package (the `train` extra); running the
quantized model needs onnxruntime only.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

from insactor.errors import ConfigError, UserError
from insactor.hashing import file_sha256
from insactor.planners.manifest import MANIFEST_NAME, ONNX_NAME, QuantizationRecord, load_manifest, save_manifest

ACTIVATIONS = "uint8, dynamic, one scale per tensor"
FLOAT_NODES = ("/out/MatMul",)
"""Nodes of the exported denoiser (named after its modules) left in float32: the output layer."""


def quantize_planner(manifest_path: Path, out_dir: Path, command: str) -> Path:
    """Write the int8 version of the planner at `manifest_path` into `out_dir`; returns its manifest path."""
    manifest_path = Path(manifest_path)
    if manifest_path.is_dir():
        manifest_path = manifest_path / MANIFEST_NAME
    manifest = load_manifest(manifest_path)
    if manifest.quantization is not None:
        raise UserError(f"{manifest_path}: already quantized ({manifest.quantization.weights} weights); quantize the float32 model")
    out_dir = Path(out_dir)
    if out_dir.resolve() == manifest_path.parent.resolve():
        raise UserError(f"--out {out_dir} is the source model's folder; the float32 model would be overwritten")
    try:
        import onnx
        from onnxruntime.quantization import QuantType, quantize_dynamic
    except ImportError:
        raise UserError("quantizing needs the onnx package: pip install 'insactor[train]'") from None
    source = manifest_path.parent / manifest.onnx_file
    missing = set(FLOAT_NODES) - {node.name for node in onnx.load(source).graph.node}
    if missing:
        raise ConfigError(source, "graph", f"no node {', '.join(sorted(missing))} (the output layer kept in float32); not exported by `train planner`")
    out_dir.mkdir(parents=True, exist_ok=True)
    onnx_path = out_dir / ONNX_NAME
    root_logger = logging.getLogger()
    level = root_logger.level
    root_logger.setLevel(logging.ERROR)
    try:
        quantize_dynamic(source, onnx_path, weight_type=QuantType.QInt8, op_types_to_quantize=["MatMul"],
                         nodes_to_exclude=list(FLOAT_NODES))
    finally:
        root_logger.setLevel(level)
    quantized = dataclasses.replace(
        manifest, onnx_file=ONNX_NAME, onnx_sha256=file_sha256(onnx_path),
        quantization=QuantizationRecord("int8", ACTIVATIONS, manifest.onnx_sha256, command),
    )
    out = out_dir / MANIFEST_NAME
    save_manifest(quantized, out)
    return out
