"""What every part of the node shares (`NodePart`): the robot, the node's settings, the run's
counters, its telemetry records and the safe state."""

from __future__ import annotations

from dataclasses import dataclass

from insactor.node.config import NodeConfig
from insactor.node.records import NodeRecords
from insactor.node.safe_state import SafeState
from insactor.node.stats import NodeStats
from insactor.robot import RobotConfig


@dataclass(eq=False)
class NodePart:
    """The base of the node's parts: the one robot, settings, stats, records and safe state of a run."""

    robot: RobotConfig
    config: NodeConfig
    stats: NodeStats
    records: NodeRecords
    safe: SafeState
