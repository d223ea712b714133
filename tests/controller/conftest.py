"""Shared fixtures of the controller tests: the humanoid with its walk and run clips as references, and a
tiny skill model, trained and exported once (seconds, not minutes)."""

import pytest


@pytest.fixture(scope="module")
def walk_and_run():
    """(robot, [walk reference, run reference]) of the built-in humanoid."""
    from insactor.controller.reference import reference_from_clip
    from insactor.datasets.deepmimic import import_clip
    from insactor.robot import load_robot
    from insactor.sim.model import build_model

    robot = load_robot()
    model = build_model(robot)
    return robot, [reference_from_clip(import_clip(c, robot), robot, model=model) for c in ("humanoid3d_walk", "humanoid3d_run")]


@pytest.fixture(scope="session")
def tiny_skill(tmp_path_factory):
    """(trainer, folder) of a one-round skill run on the walk clip and one plan, exported to ONNX."""
    pytest.importorskip("torch")
    from insactor.controller.training.config import SkillTrainConfig
    from insactor.controller.training.export import export
    from insactor.controller.training.train_skills import train

    run = tmp_path_factory.mktemp("skill_run")
    config = SkillTrainConfig(clips=("humanoid3d_walk",), rounds=1, worlds=2, ticks_per_round=40, wm_steps=3,
                              wm_batch=32, policy_steps=2, policy_batch=16, policy_horizon=4,
                              warm_start_steps=3, plans=1)
    trainer = train(config, run, log=lambda m: None)
    folder = tmp_path_factory.mktemp("skill_model")
    export(trainer, folder, command="insactor train skills --test")
    return trainer, folder
