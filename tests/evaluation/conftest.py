"""Fixtures for the evaluation tests: models loaded once per session (the committed ONNX models on
real MuJoCo), and a retrieval evaluator trained for a few steps on the unaugmented clips."""

from __future__ import annotations

import pytest

from insactor.evaluation.episodes import Resources


@pytest.fixture(scope="session")
def resources():
    """The robot, skill models and planners, loaded on first use and shared by the tests."""
    return Resources()


@pytest.fixture(scope="session")
def scorer():
    """A FidelityScorer trained for 3 steps on the 20 clips without augmentation (the figures are
    meaningless; their structure and invariants are what the tests check)."""
    pytest.importorskip("torch")
    from insactor.evaluation.fidelity import FidelityScorer
    from insactor.planners.corpus import CorpusConfig
    from insactor.planners.errands import ErrandConfig
    from insactor.planners.evaluator import EvaluatorConfig

    return FidelityScorer.train(196, EvaluatorConfig(steps=3), corpus_config=CorpusConfig(chain_count=0, speed_factors=(1.0,), mirror=False, errands=ErrandConfig(count=0)))
