"""Goal tracking: the instruction and waypoints the plans are asked for, what the user types during
the run, waypoints reached, and arrival at the last one."""

from __future__ import annotations

import queue
from dataclasses import InitVar, dataclass, field

import numpy as np

from insactor.node.messages import Instruction, PlanReason
from insactor.node.part import NodePart
from insactor.node.plan_scheduler import PlanScheduler
from insactor.sim.standing import size_scale


@dataclass(eq=False)
class GoalTracker(NodePart):
    """What the character is asked to do: `text` (the text plans are asked for) and the pending
    `waypoints`, the next first; a detour (a get-up) plans its own text without waypoints meanwhile.
    The first instruction is recorded when the tracker is made."""

    instruction: InitVar[Instruction]
    plans: PlanScheduler
    inputs: "queue.SimpleQueue[Instruction] | None" = None
    text: str = field(init=False)
    waypoints: list[tuple[float, float]] = field(init=False)
    last_waypoint: tuple[float, float] | None = field(init=False)
    last_waypoint_reached: bool = field(default=False, init=False)
    arrived: bool = field(default=False, init=False)
    _resume_text: str | None = field(default=None, init=False)
    _reach_m: float = field(init=False)
    _arrive_m: float | None = field(init=False)

    def __post_init__(self, instruction: Instruction) -> None:
        self.text = instruction.text or ""
        self.waypoints = list(instruction.waypoints_xy)
        self.last_waypoint = self.waypoints[-1] if self.waypoints else None
        scale = size_scale(self.robot)
        self._reach_m = self.config.waypoint_reach_m * scale
        self._arrive_m = None if self.config.arrive_m is None else self.config.arrive_m * scale
        self.records.instruction(self.text, self.waypoints)

    @property
    def on_detour(self) -> bool:
        """Whether a detour's text is planned instead of the instruction."""
        return self._resume_text is not None

    @property
    def plan_waypoints(self) -> tuple[tuple[float, float], ...]:
        """The waypoints plans are asked toward (none on a detour)."""
        return () if self.on_detour else tuple(self.waypoints)

    def detour(self, text: str) -> None:
        """Plan `text` instead of the instruction until `end_detour`; instructions typed meanwhile
        wait for its end."""
        self._resume_text = self.text
        self.text = text

    def end_detour(self) -> None:
        """The detour is over: back to the instruction (planned again, unless the run ends)."""
        self.text = self._resume_text
        self._resume_text = None

    def check_position(self, qpos: np.ndarray, t_s: float) -> None:
        """The root at `qpos[:2]`: the next waypoint reached, the last one arrived at (the distances
        of the config scaled to the robot: `sim.standing.size_scale`)."""
        if self.waypoints and np.hypot(*(qpos[:2] - self.waypoints[0])) < self._reach_m:
            self._reached()
        if (len(self.waypoints) == 1 and not self.arrived and not self.on_detour and self._arrive_m is not None
                and np.hypot(*(qpos[:2] - self.waypoints[0])) < self._arrive_m):
            self._arrive(t_s)

    def _reached(self) -> None:
        """The next waypoint is reached: on to the one after it. The last one stays the goal of every
        later plan, so the character stays there instead of walking on."""
        if len(self.waypoints) > 1:
            self.stats.waypoints_reached += 1
            self.waypoints.pop(0)
        elif not self.last_waypoint_reached:
            self.stats.waypoints_reached += 1
            self.last_waypoint_reached = True

    def _arrive(self, t_s: float) -> None:
        """The character is within `arrive_m` of its last waypoint: the plans are dropped (the one in
        flight superseded) and it holds the standing pose where it is until a new instruction or
        waypoint comes."""
        self.arrived = True
        self.stats.arrived_at_s = round(t_s, 6)
        self.plans.drop_plans(None)
        self.records.arrived(t_s, self.waypoints[0])

    def read_inputs(self, t_s: float) -> None:
        """Take every instruction typed since the last tick."""
        if self.inputs is None:
            return
        while True:
            try:
                msg = self.inputs.get_nowait()
            except queue.Empty:
                return
            self._take(msg, t_s)

    def _take(self, msg: Instruction, t_s: float) -> None:
        """A new text replaces the instruction, new waypoints replace or extend the pending ones; both
        are planned at once (after the detour, on one)."""
        if msg.text is not None and self.on_detour:
            self._resume_text = msg.text
        elif msg.text is not None:
            self.text = msg.text
        if msg.add_waypoints:
            self.waypoints.extend(msg.waypoints_xy)
        elif msg.waypoints_xy or msg.text is not None:
            self.waypoints = list(msg.waypoints_xy)
        if self.waypoints:
            self.last_waypoint = self.waypoints[-1]
        self.last_waypoint_reached = False
        self.arrived = False
        if self.on_detour:
            self.records.instruction(self._resume_text, self.waypoints, t_s)
            return
        self.plans.supersede(PlanReason.INSTRUCTION if msg.text is not None else PlanReason.WAYPOINT)
        self.records.instruction(self.text, self.waypoints, t_s)
