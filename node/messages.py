"""Messages between the user, the control loop and the planner worker (plain, picklable dataclasses)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from insactor.controller.skill_features import PlanTargets


@dataclass(frozen=True)
class Instruction:
    """A new instruction; `waypoints_xy` (world x, y in m) replace the pending ones when given.

    `add_waypoints` appends instead of replacing; `text` None keeps the current instruction."""

    text: str | None
    waypoints_xy: tuple[tuple[float, float], ...] = ()
    add_waypoints: bool = False


class PlanReason(enum.StrEnum):
    """Why the node asks for a plan (its value is what telemetry records)."""

    START = "start"
    INSTRUCTION = "instruction"
    WAYPOINT = "waypoint"
    RETRY = "retry"
    HORIZON = "horizon"
    GOAL = "goal"
    GET_UP = "get-up"
    RESET = "reset"


@dataclass(frozen=True)
class PlanJob:
    """One planning request: instruction, remaining waypoints and the executed history as joint
    coordinates (H, nq) / (H, nv) (RobotLayout), its last row measured at control tick `request_tick`."""

    plan_id: int
    text: str
    waypoints_xy: tuple[tuple[float, float], ...]
    history_qpos: np.ndarray
    history_qvel: np.ndarray
    request_tick: int
    seed: int
    reason: PlanReason
    ddim_steps: int | None = None


@dataclass(frozen=True)
class PlannedPosture:
    """Per plan frame, whether the plan itself has the pelvis below the fall test's height (`low`)
    or the torso tilted past its angle (`tilted`): the node does not call those a fall."""

    low: np.ndarray
    tilted: np.ndarray


@dataclass(frozen=True)
class PlanResult:
    """A finished plan, stamped: frame `history_frames - 1` is the state measured at `request_tick`.

    `targets` is what the loop tracks; `states` are the plan's states (world frame, sim/state.py
    layout), kept by a thread worker and dropped by a process worker (the loop does not need them,
    and would nearly double the bytes); `error` is set instead when planning raised (a user error
    such as a waypoint too far); `posture` says which frames break the fall test by design."""

    plan_id: int
    request_tick: int
    reason: PlanReason
    text: str
    waypoints_xy: tuple[tuple[float, float], ...]
    states: np.ndarray | None
    targets: PlanTargets | None
    history_frames: int
    waypoint_errors_m: tuple[float, ...]
    unknown_words: tuple[str, ...]
    planner_ms: float
    error: str | None = None
    posture: PlannedPosture | None = None

    @property
    def start_tick(self) -> int:
        """The control tick of frame 0."""
        return self.request_tick - self.history_frames + 1
