"""The planner model manifest: a JSON file beside the ONNX denoiser that says what the model expects.

It records the state layout (dim, body names), the plan rate and length, the feature
normalisation, the text encoder, the diffusion schedule, the default sampling settings, the
corpus hash, the training command, the ONNX file's sha256, `known_inputs: true` (the denoiser
takes the known entries and their mask as inputs: the only form the sampler runs), and for a
model whose weights were quantized after training (`planners.quantize`) how that was done
(`quantization`; absent or null: float32 weights as trained).
`load_manifest` validates every field before the runtime touches the model; a corrupt or
mismatching file raises ConfigError naming the file and the field.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from insactor.errors import ConfigError
from insactor.hashing import matches_sha256
from insactor.planners.schedule import Schedule
from insactor.planners.text_encoder import EMBED_DIM, ENCODER_ID
from insactor.sim.state import StateLayout

MANIFEST_FORMAT = "insactor-planner/1"
ONNX_NAME = "planner.onnx"
MANIFEST_NAME = "planner.json"


@dataclass(frozen=True)
class TrainingRecord:
    """How the model was made: the exact command, steps, wall time and processes."""

    command: str
    steps: int
    seconds: float
    world_size: int
    finished_utc: str


@dataclass(frozen=True)
class QuantizationRecord:
    """How a trained model's ONNX file was quantized: the weight type, the activations, the float
    model it came from (its ONNX sha256) and the exact command."""

    weights: str
    activations: str
    source_onnx_sha256: str
    command: str


@dataclass(frozen=True)
class PlannerManifest:
    """Everything the sampler needs to know about one exported denoiser."""

    onnx_file: str
    onnx_sha256: str
    state_dim: int
    body_names: tuple[str, ...]
    fps: float
    plan_frames: int
    feature_mean: tuple[float, ...]
    feature_std: tuple[float, ...]
    text_encoder: str
    text_dim: int
    diffusion: Schedule
    prediction: str
    ddim_steps: int
    guidance: float
    corpus_hash: str
    vocabulary: tuple[str, ...]
    training: TrainingRecord
    waypoint_guidance: float | None = None
    quantization: QuantizationRecord | None = None
    format: str = MANIFEST_FORMAT

    @property
    def goal_guidance(self) -> float:
        """The guidance scale of plans with a goal (`waypoint_guidance`, or `guidance` when unset)."""
        return self.guidance if self.waypoint_guidance is None else self.waypoint_guidance

    @property
    def layout(self) -> StateLayout:
        """The state layout the model was trained on."""
        return StateLayout(self.body_names)

    def mean_std(self) -> tuple[np.ndarray, np.ndarray]:
        """Normalisation as float32 arrays of shape (state_dim,)."""
        return np.array(self.feature_mean, dtype=np.float32), np.array(self.feature_std, dtype=np.float32)

    def to_json(self) -> str:
        """The manifest as pretty JSON."""
        raw = asdict(self)
        raw["body_names"] = list(self.body_names)
        raw["known_inputs"] = True
        return json.dumps(raw, indent=1) + "\n"


def save_manifest(manifest: PlannerManifest, path: Path) -> None:
    """Write the manifest JSON."""
    Path(path).write_text(manifest.to_json())


def _get(path: Path, raw: dict, key: str, kind: type | tuple[type, ...]) -> Any:
    if key not in raw:
        raise ConfigError(path, key, "missing")
    value = raw[key]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or isinstance(value, bool):
        name = kind.__name__ if isinstance(kind, type) else "/".join(k.__name__ for k in kind)
        raise ConfigError(path, key, f"expected {name}, got {value!r}")
    return value


def _floats(path: Path, raw: dict, key: str, n: int, positive: bool = False) -> tuple[float, ...]:
    value = _get(path, raw, key, list)
    if len(value) != n or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value):
        raise ConfigError(path, key, f"expected {n} finite numbers")
    if positive and min(value) <= 0:
        raise ConfigError(path, key, "every entry must be > 0")
    return tuple(float(v) for v in value)


def _require_known_inputs(path: Path, raw: dict) -> None:
    value = raw.get("known_inputs")
    if value is not True:
        raise ConfigError(path, "known_inputs", f"expected true (the sampler gives the denoiser the known entries and their "
                                                f"mask; retrain a model without them), got {value!r}")


def _optional_positive(path: Path, raw: dict, key: str) -> float | None:
    value = raw.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
        raise ConfigError(path, key, f"expected a positive number or null, got {value!r}")
    return float(value)


def _quantization(path: Path, raw: dict) -> QuantizationRecord | None:
    value = raw.get("quantization")
    if value is None:
        return None
    fields = ("weights", "activations", "source_onnx_sha256", "command")
    if not isinstance(value, dict) or any(not isinstance(value.get(k), str) for k in fields):
        raise ConfigError(path, "quantization", f"expected null or an object with the strings {', '.join(fields)}")
    return QuantizationRecord(*(value[k] for k in fields))


def load_manifest(path: Path, layout: StateLayout | None = None, check_onnx: bool = True) -> PlannerManifest:
    """Read and validate a manifest; with `layout`, also check the model matches the runtime's state layout."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(path, "file", "no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(path, "file", f"not a valid JSON manifest ({exc})") from None
    if not isinstance(raw, dict):
        raise ConfigError(path, "file", "expected a JSON object")
    fmt = _get(path, raw, "format", str)
    if fmt != MANIFEST_FORMAT:
        raise ConfigError(path, "format", f"expected {MANIFEST_FORMAT!r}, got {fmt!r}")
    body_names = tuple(_get(path, raw, "body_names", list))
    dim = _get(path, raw, "state_dim", int)
    if dim != StateLayout(body_names).dim:
        raise ConfigError(path, "state_dim", f"{dim} does not fit {len(body_names)} bodies (expected {StateLayout(body_names).dim})")
    if layout is not None and (body_names != layout.body_names or dim != layout.dim):
        raise ConfigError(path, "body_names", f"model is for bodies {list(body_names)}, the robot has {list(layout.body_names)}")
    text_encoder = _get(path, raw, "text_encoder", str)
    if text_encoder != ENCODER_ID:
        raise ConfigError(path, "text_encoder", f"model was trained with {text_encoder!r}, this insactor has {ENCODER_ID!r}")
    text_dim = _get(path, raw, "text_dim", int)
    if text_dim != EMBED_DIM:
        raise ConfigError(path, "text_dim", f"expected {EMBED_DIM}, got {text_dim}")
    prediction = _get(path, raw, "prediction", str)
    if prediction != "x0":
        raise ConfigError(path, "prediction", f"only x0-prediction is supported, got {prediction!r}")
    diff = _get(path, raw, "diffusion", dict)
    try:
        schedule = Schedule(int(diff["train_steps"]), float(diff["beta_start"]), float(diff["beta_end"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(path, "diffusion", f"needs train_steps, beta_start, beta_end ({exc})") from None
    plan_frames = _get(path, raw, "plan_frames", int)
    if plan_frames < 8:
        raise ConfigError(path, "plan_frames", f"must be >= 8, got {plan_frames}")
    ddim_steps = _get(path, raw, "ddim_steps", int)
    if not 1 <= ddim_steps <= schedule.train_steps:
        raise ConfigError(path, "ddim_steps", f"must be in 1..{schedule.train_steps}, got {ddim_steps}")
    fps = _get(path, raw, "fps", float)
    if fps <= 0:
        raise ConfigError(path, "fps", f"must be > 0, got {fps}")
    tr = _get(path, raw, "training", dict)
    try:
        training = TrainingRecord(str(tr["command"]), int(tr["steps"]), float(tr["seconds"]), int(tr["world_size"]), str(tr["finished_utc"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(path, "training", f"incomplete record ({exc})") from None
    _require_known_inputs(path, raw)
    manifest = PlannerManifest(
        onnx_file=_get(path, raw, "onnx_file", str),
        onnx_sha256=_get(path, raw, "onnx_sha256", str),
        state_dim=dim,
        body_names=body_names,
        fps=fps,
        plan_frames=plan_frames,
        feature_mean=_floats(path, raw, "feature_mean", dim),
        feature_std=_floats(path, raw, "feature_std", dim, positive=True),
        text_encoder=text_encoder,
        text_dim=text_dim,
        diffusion=schedule,
        prediction=prediction,
        ddim_steps=ddim_steps,
        guidance=_get(path, raw, "guidance", float),
        corpus_hash=_get(path, raw, "corpus_hash", str),
        vocabulary=tuple(_get(path, raw, "vocabulary", list)),
        training=training,
        waypoint_guidance=_optional_positive(path, raw, "waypoint_guidance"),
        quantization=_quantization(path, raw),
    )
    if check_onnx:
        onnx_path = path.parent / manifest.onnx_file
        if not onnx_path.is_file():
            raise ConfigError(path, "onnx_file", f"no such file {str(onnx_path)!r}")
        if not matches_sha256(onnx_path, manifest.onnx_sha256):
            raise ConfigError(path, "onnx_sha256", f"does not match {onnx_path.name} (file changed or corrupt)")
    return manifest
