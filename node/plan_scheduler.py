"""Plan scheduling: when to ask the planner worker for a plan and why, what to do with what comes
back (checked, stamped, offered to the plan buffer, or superseded, rejected, failed), and the
planner's health (a crash restarts it, too many crashes are the safe state)."""

from __future__ import annotations

import collections
import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

from insactor.node.history import StateHistory
from insactor.node.messages import PlanJob, PlanReason, PlanResult
from insactor.node.part import NodePart
from insactor.node.plan_buffer import PlanBuffer, bad_frames, frame_problems


@dataclass
class InFlight:
    """The job the planner is working on: when it was sent (wall), whether it was asked for while
    the character held the standing pose, and whether something since has made it out of date."""

    job: PlanJob
    sent_s: float
    from_hold: bool
    superseded: bool = False


@dataclass(eq=False)
class PlanScheduler(NodePart):
    """One plan in flight at a time; its results go into `buffer` (the active plan and the next)."""

    planner: Any
    history: StateHistory
    buffer: PlanBuffer = field(default_factory=PlanBuffer, init=False)
    inflight: InFlight | None = field(default=None, init=False)
    wanted: PlanReason | None = field(default=PlanReason.START, init=False)
    next_plan_id: int = field(default=1, init=False)
    last_request_tick: int = field(default=0, init=False)
    _restarts: collections.deque[float] = field(default_factory=collections.deque, init=False)

    def __post_init__(self) -> None:
        robot, config = self.robot, self.config
        self.dt_s = robot.control_dt_s
        self.budget_ticks = robot.ticks_in(config.plan_budget_s)
        self.lead_frames = robot.ticks_in(config.replan_lead_s)
        self.goal_replan_ticks = None if config.goal_replan_s is None else robot.ticks_in(config.goal_replan_s)

    def supersede(self, reason: PlanReason | None) -> None:
        """What the plan in flight was asked for no longer holds (it is dropped when it comes back):
        ask for a new plan for `reason` (None: none for now)."""
        if self.inflight is not None:
            self.inflight.superseded = True
        self.wanted = reason

    def drop_plans(self, reason: PlanReason | None) -> None:
        """Drop the active and the pending plan too (the character holds the standing pose), then supersede."""
        self.buffer = PlanBuffer()
        self.supersede(reason)

    def request(self, tick: int, text: str, waypoints: tuple[tuple[float, float], ...]) -> None:
        """Ask for a plan of `text` toward `waypoints` from the history up to `tick`, unless one is in
        flight: when one is wanted (start, instruction, waypoint, retry, recovery), when the plan runs
        low, or every `goal_replan_s` while there are waypoints."""
        if self.inflight is not None:
            return
        if self.wanted is None and self.buffer.pending is None and self.buffer.frames_left(tick) <= self.lead_frames:
            self.wanted = PlanReason.HORIZON
        if (self.wanted is None and self.buffer.pending is None and waypoints and self.goal_replan_ticks is not None
                and tick - self.last_request_tick >= self.goal_replan_ticks):
            self.wanted = PlanReason.GOAL
        if self.wanted is None:
            return
        history_qpos, history_qvel = self.history.window(tick)
        job = PlanJob(plan_id=self.next_plan_id, text=text, waypoints_xy=waypoints, history_qpos=history_qpos,
                      history_qvel=history_qvel, request_tick=tick, seed=self.config.seed + self.next_plan_id,
                      reason=self.wanted, ddim_steps=self.config.ddim_steps)
        self.next_plan_id += 1
        self.last_request_tick = tick
        self.wanted = None
        from_hold = self.buffer.frame_for(tick) is None
        self.inflight = InFlight(job, time.perf_counter(), from_hold)
        self.planner.submit(job)
        self.stats.replans += 1
        self.records.requested(job, (tick + 1) * self.dt_s)

    def collect(self, tick: int, t_s: float) -> None:
        """Planner results -> checked, stamped, offered to the buffer (or counted as failed,
        superseded or rejected; a rejected plan is asked for again)."""
        for result in self.planner.poll():
            flight = self.inflight
            if flight is None or result.plan_id != flight.job.plan_id:
                continue
            latency_ms = (time.perf_counter() - flight.sent_s) * 1e3
            self.inflight = None
            self.stats.plan_latency_ms.append(latency_ms)
            self.stats.planner_ms.append(result.planner_ms)
            if result.error is not None:
                self.stats.plan_errors += 1
                self.records.answered(result, t_s, latency_ms, "error", message=result.error)
                self.records.fault(t_s, "plan_error", result.error)
                continue
            if flight.superseded:
                self.stats.plans_superseded += 1
                self.records.answered(result, t_s, latency_ms, "superseded")
                continue
            bad = bad_frames(result.targets, self.config.limits)
            if bad:
                self.stats.plans_rejected += 1
                self.stats.rejected_frames += bad
                if self.wanted is None:
                    self.wanted = PlanReason.RETRY
                self.records.answered(result, t_s, latency_ms, "rejected", bad_frames=bad)
                why = ", ".join(f"{name} {n}" for name, n in frame_problems(result.targets, self.config.limits).items())
                self.records.fault(t_s, "plan_rejected", f"plan {result.plan_id}: {bad} of {result.targets.frames} frames rejected ({why})")
                continue
            self._offer(result, tick, flight.from_hold)
            self.records.answered(result, t_s, latency_ms, "received", frames=result.targets.frames,
                                  history_frames=result.history_frames, waypoints_xy=[list(w) for w in result.waypoints_xy])

    def _offer(self, result: PlanResult, tick: int, from_hold: bool) -> None:
        """A checked plan into the buffer, due at once (paced) or `plan_budget_s` after its request (headless)."""
        due = max(tick + 1 if self.config.realtime else result.request_tick + self.budget_ticks, tick + 1)
        if from_hold and self.buffer.frame_for(tick) is None:
            # Asked for and awaited holding the standing pose: the character waited where the
            # plan begins, so a late plan is entered as on time, plan_budget_s into it.
            result = dataclasses.replace(result, request_tick=max(result.request_tick, due - self.budget_ticks))
        self.buffer.offer(result, due)

    def check_planner(self, tick: int, t_s: float) -> None:
        """Planner crash (seen during control tick `tick`, recorded at `t_s`): restart it (and resend
        the job), or the safe state after too many crashes within `restart_window_s`."""
        if self.planner.alive():
            return
        now = time.monotonic()
        while self._restarts and now - self._restarts[0] > self.config.restart_window_s:
            self._restarts.popleft()
        if len(self._restarts) >= self.config.max_planner_restarts:
            self.safe.enter(f"planner crashed {len(self._restarts) + 1} times within {self.config.restart_window_s:g} s", tick)
            return
        self._restarts.append(now)
        self.stats.planner_restarts += 1
        self.records.fault(t_s, "planner_crash", f"planner worker died; restart {self.stats.planner_restarts}")
        self.planner.restart()
        if self.inflight is not None:
            self.planner.submit(self.inflight.job)
            self.inflight.sent_s = time.perf_counter()

    def wait_for_due_plan(self, tick: int) -> None:
        """Headless: a plan due now is waited for (up to plan_timeout_s wall; then the planner counts as crashed)."""
        if self.inflight is None or self.safe.reason is not None or tick < self.inflight.job.request_tick + self.budget_ticks:
            return
        t_s = tick * self.dt_s
        started = time.perf_counter()
        end = started + self.config.plan_timeout_s
        while self.inflight is not None and time.perf_counter() < end and self.safe.reason is None:
            if not self.planner.wait(min(0.05, max(0.0, end - time.perf_counter()))):
                self.check_planner(tick, t_s)
                continue
            self.collect(tick - 1, t_s)
        self.stats.plan_wait_s += time.perf_counter() - started
        if self.inflight is not None and self.safe.reason is None:
            self.records.fault(t_s, "planner_late", f"no plan {self.config.plan_timeout_s:g} s after it was due; restarting the planner")
            self.planner.close()
            self.check_planner(tick, t_s)

    def install_due(self, tick: int) -> None:
        """Make the pending plan the active one if it is due at `tick`."""
        result = self.buffer.install_due(tick)
        if result is not None:
            self.stats.plans_installed += 1
            self.records.installed(result, tick * self.dt_s)

    def install_first(self) -> PlanResult:
        """The pending plan becomes the active one with its frame 0 at tick 0 (deploy's first plan)."""
        first = dataclasses.replace(self.buffer.pending, request_tick=self.buffer.pending.history_frames - 1)
        self.buffer.pending = None
        self.buffer.active = first
        self.stats.plans_installed += 1
        return first
