"""Opening ONNX models on onnxruntime the one way insactor runs them: CPU, few threads, clear errors."""

from __future__ import annotations

from pathlib import Path

from insactor.errors import ConfigError


def open_session(path: Path, threads: int = 1, fixed_dims: dict[str, int] | None = None):
    """An onnxruntime session on `path` with `threads` intra-op threads, the graph's named
    dimensions in `fixed_dims` fixed to those sizes (onnxruntime then folds the shape computations
    on them); a file onnxruntime cannot load raises ConfigError naming it."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    for name, size in (fixed_dims or {}).items():
        options.add_free_dimension_override_by_name(name, size)
    try:
        return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types for corrupt files
        raise ConfigError(path, "file", f"onnxruntime cannot load it ({str(exc).splitlines()[0]})") from None
