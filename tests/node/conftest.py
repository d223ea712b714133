"""Fixtures for the node tests: the humanoid, the committed skill and planner models (loaded once),
and a factory of nodes on MuJoCo with the planner on a thread (process-mode tests start their own)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from insactor.controller.commands import committed_skill_folder
from insactor.controller.skill_model import SkillModel
from insactor.node.backends import simulated
from insactor.node.config import NodeConfig
from insactor.node.loop import Node
from insactor.node.messages import Instruction
from insactor.node.policy import BoundSkill
from insactor.node.planner_worker import PlanService, ThreadPlanner
from insactor.node.session import standing_qpos, standing_targets
from insactor.node.telemetry import NullTelemetry
from insactor.planners.sampler import Planner
from insactor.robot import load_robot
from insactor.sim.world import World


@pytest.fixture(scope="session")
def robot():
    return load_robot()


@pytest.fixture(scope="session")
def skill(robot):
    """The committed full skill model, bound for one character per call as the node runs it."""
    return BoundSkill(SkillModel(committed_skill_folder("full"), robot))


@pytest.fixture(scope="session")
def service():
    """The committed planner with the humanoid, loaded once for the whole session."""
    return PlanService(Planner())


@dataclasses.dataclass
class Spec:
    """A ThreadPlanner spec whose build() hands out an already built service."""

    service: object

    def build(self):
        return self.service


class Recording:
    """Telemetry that keeps every message in memory."""

    path = None
    records = True

    def __init__(self):
        self.messages: list[tuple[str, dict]] = []

    def write(self, topic, message):
        self.messages.append((topic, message))

    def flush(self):
        pass

    def close(self):
        pass

    def of(self, topic, **match):
        return [m for t, m in self.messages if t == topic and all(m.get(k) == v for k, v in match.items())]


@pytest.fixture
def make_node(robot, skill, service):
    """make_node(service=None, text=..., **config) -> (node, world); planners are closed at teardown."""
    made = []

    def make(svc=None, text="a person walks forward", waypoints=(), telemetry=None, skill_model=None, inputs=None, **config):
        world = World(robot)
        world.reset_to_qpos(standing_qpos(robot), np.zeros(34))
        planner = ThreadPlanner(Spec(svc or service))
        planner.start()
        node = Node(robot, simulated(world), skill_model or skill, planner, NodeConfig(planner_mode="thread", **config),
                    Instruction(text, tuple(waypoints)), standing_targets(robot), telemetry or NullTelemetry(), inputs=inputs,
                    log=lambda m: None)
        made.append(node)
        return node, world

    yield make
    for node in made:
        node.planner.close()
