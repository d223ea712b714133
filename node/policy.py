"""The skill model on the control thread: one character per call, on a session of its own whose
batch dimension is fixed to 1 (onnxruntime folds the graph's shape computations) and through an
onnxruntime I/O binding, so a tick allocates no input or output arrays (`SkillModel.act` casts
both inputs and builds the feed dictionary and the output list every call)."""

from __future__ import annotations

import numpy as np
import onnxruntime as ort

from insactor.controller.skill_model import BATCH_DIM, ONNX_NAME, SkillModel
from insactor.onnx_session import open_session


class BoundSkill:
    """`SkillModel.act` for batches of one, with float32 input and output buffers bound once: the
    same graph on the same float32 inputs, so the same targets (tests/node/test_policy.py)."""

    def __init__(self, skill: SkillModel):
        self.skill = skill
        self._current = np.zeros((1, skill.manifest.current_dim), np.float32)
        self._target = np.zeros((1, skill.manifest.target_dim), np.float32)
        self._out = np.zeros((1, len(skill.manifest.joint_names)), np.float32)
        self.session = open_session(skill.folder / ONNX_NAME, 1, {BATCH_DIM: 1})
        self._binding = self.session.io_binding()
        self._binding.bind_ortvalue_input("current", ort.OrtValue.ortvalue_from_numpy(self._current))
        self._binding.bind_ortvalue_input("target", ort.OrtValue.ortvalue_from_numpy(self._target))
        self._binding.bind_ortvalue_output("targets_rad", ort.OrtValue.ortvalue_from_numpy(self._out))

    @property
    def name(self) -> str:
        """The skill model's name."""
        return self.skill.name

    def limit(self, raw_rad: np.ndarray, last_rad: np.ndarray) -> np.ndarray:
        """`SkillModel.limit`: the model's trained rate limit from the last applied targets."""
        return self.skill.limit(raw_rad, last_rad)

    def act(self, current: np.ndarray, target: np.ndarray) -> np.ndarray:
        """PD targets (1, joints) in rad for current and target features (1, FeatureSizes); a new array each call."""
        self._current[:] = current
        self._target[:] = target
        self.session.run_with_iobinding(self._binding)
        return self._out.copy()
