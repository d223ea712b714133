"""The fixed-rate skill loop: measured state + next planned frame -> skill CVAE -> PD targets.

Per skill tick: wait for the deadline (paced runs), read, pick the target frame (the active plan's
next frame, or the standing pose when there is none), run the skill model and its trained rate
limit (from the last targets, or the measured pose after a start or a stand-up), write (an inner loop
writes targets interpolated between skill ticks), then the housekeeping that must not delay the
write: instructions, planner results, watchdogs, replan requests, telemetry.
"""

from __future__ import annotations

import collections
import dataclasses
import queue
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from insactor.errors import UserError
from insactor.hal.interface import HalFault
from insactor.node.backends import Measured
from insactor.node.config import FallRecovery, NodeConfig
from insactor.node.features import PlanTargets, heading
from insactor.node.messages import Instruction, PlanJob, PlanResult
from insactor.node.plan_buffer import PlanBuffer, bad_frames, frame_problems
from insactor.node.stats import LatencyHistogram
from insactor.robot import RobotConfig
from insactor.sim.pacing import DeadlineClock

HOLD, TRACK, SAFE = "hold", "track", "safe"


@dataclass
class NodeStats:
    """Counters and timing of one run (bounded memory)."""

    ticks: int = 0
    hold_ticks: int = 0
    replans: int = 0
    plans_installed: int = 0
    plans_rejected: int = 0
    rejected_frames: int = 0
    plans_superseded: int = 0
    plan_errors: int = 0
    planner_restarts: int = 0
    missed_deadlines: int = 0
    inner_missed: int = 0
    waypoints_reached: int = 0
    arrived_at_s: float | None = None
    falls: int = 0
    fell_at_s: float | None = None
    getups: int = 0
    getup_failures: int = 0
    getup_s: list[float] = field(default_factory=list)
    plan_wait_s: float = 0.0
    loop_late: LatencyHistogram = field(default_factory=LatencyHistogram)
    inner_late: LatencyHistogram = field(default_factory=LatencyHistogram)
    policy: LatencyHistogram = field(default_factory=LatencyHistogram)
    plan_latency_ms: list[float] = field(default_factory=list)
    planner_ms: list[float] = field(default_factory=list)


class Node:
    """The controller node on one backend; `run(seconds)` returns the stats."""

    def __init__(self, robot: RobotConfig, backend: Any, skill: Any, planner: Any, config: NodeConfig,
                 instruction: Instruction, stand: PlanTargets, telemetry: Any,
                 inputs: "queue.SimpleQueue[Instruction] | None" = None, log: Callable[[str], None] = print,
                 on_tick: Callable[[], bool] | None = None):
        self.robot = robot
        self.backend = backend
        self.skill = skill
        self.planner = planner
        self.config = config
        self.stand = stand
        self.telemetry = telemetry
        self.inputs = inputs
        self.log = log
        self.on_tick = on_tick
        self.dt_s = robot.control_dt_s
        self.ratio = config.inner_ratio(robot.control_hz, robot.physics_substeps)
        self.substeps_per_inner = robot.physics_substeps // self.ratio
        self.budget_ticks = robot.ticks_in(config.plan_budget_s)
        self.lead_frames = robot.ticks_in(config.replan_lead_s)
        self.goal_replan_ticks = None if config.goal_replan_s is None else robot.ticks_in(config.goal_replan_s)
        self.last_request_tick = 0
        self.buffer = PlanBuffer()
        self.stats = NodeStats()
        self.text = instruction.text or ""
        self.waypoints: list[tuple[float, float]] = list(instruction.waypoints_xy)
        self.last_waypoint = self.waypoints[-1] if self.waypoints else None
        self.last_waypoint_reached = False
        self.arrived = False
        self.generation = 0
        self.next_plan_id = 1
        self.inflight: PlanJob | None = None
        self.inflight_generation = 0
        self.inflight_sent_s = 0.0
        self.inflight_from_hold = False
        self._getting_up_since: int | None = None
        self._upright_ticks = 0
        self._resume_text: str | None = None
        self.wanted: str | None = "start"
        self.safe_reason: str | None = None
        self.mode = HOLD
        self.tick = 0
        self.ended_by_fall = False
        self.final_xy = np.zeros(2)
        self._hinges = backend.layout.hinge_qpos
        self._hist_qpos = np.zeros((config.history_frames, backend.layout.nq))
        self._hist_qvel = np.zeros((config.history_frames, backend.layout.nv))
        self._history_start_tick = 0
        self._stand_up_at: tuple[np.ndarray, float] | None = None
        self._restarts: collections.deque[float] = collections.deque()
        self._overruns: collections.deque[bool] = collections.deque(maxlen=config.overrun_storm[1])
        self._last_targets: np.ndarray | None = None
        self._instruction_log(self.text, self.waypoints)

    # --- before the loop (deploy) ------------------------------------------------------------------

    def prime(self) -> PlanResult:
        """The first plan, from the measured pose, before arming and the loop (deploy): waits for it
        (up to `plan_timeout_s`); it becomes the active plan with its frame 0 at tick 0."""
        measured = self.backend.read()
        self._hist_qpos[0], self._hist_qvel[0] = measured.qpos, measured.qvel
        end = time.perf_counter() + self.config.plan_timeout_s
        while self.buffer.pending is None:
            if time.perf_counter() > end or self.safe_reason is not None:
                raise UserError(f"no usable first plan within {self.config.plan_timeout_s:g} s" + (f" ({self.safe_reason})" if self.safe_reason else ""))
            self._request(0)
            if self.planner.wait(0.05):
                self._collect(0, 0.0)
            self._check_planner(0.0)
        first = dataclasses.replace(self.buffer.pending, request_tick=self.buffer.pending.history_frames - 1)
        self.buffer.pending = None
        self.buffer.active = first
        self.stats.plans_installed += 1
        return first

    def soft_start(self, seconds: float, pose_rad: np.ndarray) -> int:
        """Hold `pose_rad` (the safety layer ramps from the armed pose to it) for `seconds` of
        ticks, paced in paced runs; returns the ticks it took. Ends early when the backend stops
        passing targets (a stop request, a fault)."""
        ticks = int(np.ceil(seconds * self.robot.control_hz)) + 1
        clock = self._clock(self.dt_s)
        for done in range(ticks):
            if clock is not None:
                clock.wait()
            self.backend.read()
            if not self.backend.passing:
                return done
            self.backend.write(pose_rad)
            self.backend.advance(self.robot.physics_substeps)
        self._last_targets = np.asarray(pose_rad, dtype=float)
        return ticks

    def _clock(self, period_s: float) -> DeadlineClock | None:
        """The deadline clock of a paced run (None headless)."""
        return DeadlineClock(period_s, spin_s=self.config.spin_ms / 1e3, keep_lateness=False) if self.config.realtime else None

    # --- the loop -------------------------------------------------------------------------------

    def run(self, seconds: float) -> NodeStats:
        """Run `seconds` of node time (ticks at the skill rate); ends early on a fall (unless
        `config.recover`; then on a failed get-up), a hardware fault or a stop."""
        ticks = self.robot.ticks_in(seconds)
        clock = self._clock(self.dt_s / self.ratio)
        try:
            for self.tick in range(ticks):
                if not self._one_tick(clock):
                    break
                if self.on_tick is not None and not self.on_tick():
                    break
        except HalFault as exc:
            self._go_safe(f"hardware fault: {exc.fault}", already=True)
        return self.stats

    def _one_tick(self, clock: DeadlineClock | None) -> bool:
        tick = self.tick
        late_us = self._wait(clock, skill_tick=True)
        if not self.config.realtime:
            self._wait_for_due_plan(tick)
        self._install(tick)
        if self._stand_up_at is not None:
            self._stand_up()
        measured = self.backend.read()
        if not self.backend.passing and self.safe_reason is None:
            self._go_safe(f"safety layer: {self.backend.reason}", already=True)
        frame, policy_us = None, None
        if self.safe_reason is None:
            t0 = time.perf_counter()
            frame = self.buffer.frame_for(tick)
            raw = self.skill.act(measured.features[None], self._target(measured, frame)[None])[0]
            targets = self.skill.limit(raw, self._last_targets if self._last_targets is not None else measured.qpos[self._hinges])
            policy_us = (time.perf_counter() - t0) * 1e6
            self.stats.policy.add(policy_us)
        else:
            targets = self._last_targets if self._last_targets is not None else measured.qpos[self._hinges]
        self.mode = SAFE if self.safe_reason is not None else (TRACK if frame is not None else HOLD)
        if self.mode == HOLD:
            self.stats.hold_ticks += 1
        self._write_inner(targets, 0)
        self._housekeeping(tick, measured, frame)
        if self.telemetry.records:
            self._log_tick(tick, frame, targets, measured, late_us, policy_us)
        for j in range(1, self.ratio):
            self._wait(clock, skill_tick=False)
            self._write_inner(targets, j)
        self.stats.ticks += 1
        self.final_xy = measured.qpos[:2]
        return not (self.backend.closed or self.ended_by_fall)

    def _wait(self, clock: DeadlineClock | None, skill_tick: bool) -> float | None:
        if clock is None:
            return None
        late_us = clock.wait() * 1e6
        self.stats.inner_late.add(late_us)
        if late_us > 0.5e6 * clock.period_s:
            self.stats.inner_missed += 1
        if not skill_tick:
            return late_us
        self.stats.loop_late.add(late_us)
        overrun = late_us > 0.5e6 * self.dt_s
        self.stats.missed_deadlines += int(overrun)
        self._overruns.append(overrun)
        count, window = self.config.overrun_storm
        if sum(self._overruns) >= count and self.safe_reason is None:
            self._go_safe(f"overrun storm: {sum(self._overruns)} of the last {window} skill ticks started more than half a period late")
        return late_us

    def _write_inner(self, targets: np.ndarray, j: int) -> None:
        """Inner tick j of this skill tick: targets interpolated from the last skill tick's, then physics."""
        start = self._last_targets if self._last_targets is not None else targets
        alpha = (j + 1) / self.ratio
        self.backend.write(start + alpha * (targets - start) if self.ratio > 1 else targets)
        self.backend.advance(self.substeps_per_inner)
        if j == self.ratio - 1:
            self._last_targets = targets

    def _target(self, measured: Measured, frame: int | None) -> np.ndarray:
        """Skill target features: the plan's frame, or the standing pose where the character is."""
        xy, yaw = measured.qpos[:2], heading(measured.qpos)
        if frame is None:
            return self.stand.features(0, xy, yaw, in_place=True)
        return self.buffer.active.targets.features(frame, xy, yaw)

    # --- housekeeping: inputs, planner, watchdogs -----------------------------------------------

    def _housekeeping(self, tick: int, measured: Measured, frame: int | None) -> None:
        slot = tick % self.config.history_frames
        self._hist_qpos[slot] = measured.qpos
        self._hist_qvel[slot] = measured.qvel
        t_s = (tick + 1) * self.dt_s
        if self._getting_up_since is not None:
            self._watch_getup(tick, t_s, measured)
        elif measured.fall.fallen and not self._posture_planned(measured, frame):
            self._fell(tick, t_s, measured)
        if self.waypoints and np.hypot(*(measured.qpos[:2] - self.waypoints[0])) < self.config.waypoint_reach_m:
            self._reached()
        if (len(self.waypoints) == 1 and not self.arrived and self._getting_up_since is None and self.config.arrive_m is not None
                and np.hypot(*(measured.qpos[:2] - self.waypoints[0])) < self.config.arrive_m):
            self._arrive(t_s)
        self._read_inputs(t_s)
        if self.safe_reason is not None:
            return
        self._collect(tick, t_s)
        self._check_planner(t_s)
        if self.safe_reason is None:
            self._request(tick)

    def _posture_planned(self, measured: Measured, frame: int | None) -> bool:
        """Whether the plan being tracked calls for the fallen-looking pose: each part of the fall
        test that the measured pose breaks (pelvis low, torso tilted) is broken by the plan itself
        within `planned_posture_window_s` of the tracked frame (the body lags its plan)."""
        plan = self.buffer.active
        if frame is None or plan is None or plan.posture is None or self.config.planned_posture_window_s is None:
            return False
        w = self.robot.ticks_in(self.config.planned_posture_window_s)
        near = slice(max(frame - w, 0), frame + w + 1)
        fall, test = measured.fall, self.robot.fall
        low_ok = fall.pelvis_height_m >= test.min_pelvis_height_m or bool(plan.posture.low[near].any())
        tilt_ok = fall.torso_tilt_rad <= test.max_torso_tilt_rad or bool(plan.posture.tilted[near].any())
        return low_ok and tilt_ok

    def _fell(self, tick: int, t_s: float, measured: Measured) -> None:
        """A fall: counted and reported; then (unless already in the safe state) the get-up or the
        reset of `config.recover`, or without one the safe state and the end of the run. A reset
        drops the plans and, at the start of the next tick, puts the character back on its feet where
        it lies, with a new plan from there."""
        self.stats.falls += 1
        if self.stats.fell_at_s is None:
            self.stats.fell_at_s = round(t_s, 6)
        fall = measured.fall
        what = f"fell at {t_s:.2f} s (pelvis {fall.pelvis_height_m:.2f} m, torso tilt {fall.torso_tilt_rad:.2f} rad)"
        self._fault(t_s, "fall", what)
        if self.config.recover is None or self.safe_reason is not None:
            self._end_by_fall(what)
        elif self.config.recover is FallRecovery.GET_UP:
            self._start_getup(tick, measured)
        else:
            self._stand_up_at = (measured.qpos[:2].copy(), heading(measured.qpos))
            self._history_start_tick = tick + 1
            self.buffer = PlanBuffer()
            self.generation += 1
            self.wanted = "reset"

    def _end_by_fall(self, what: str) -> None:
        self._go_safe(what)
        self.ended_by_fall = True

    def _start_getup(self, tick: int, measured: Measured) -> None:
        """Plan a get-up from the fallen state (the executed history, the fall included), lying face
        up or face down by where the root's forward axis points, with no waypoint."""
        w, x, y, z = measured.qpos[3:7]
        face_up = 2.0 * (x * z - w * y) > 0.0  # the world z of the root's forward (x) axis
        self._getting_up_since, self._upright_ticks = tick, 0
        self._resume_text = self.text
        self.text = self.config.getup_texts[0 if face_up else 1]
        self.buffer = PlanBuffer()
        self.generation += 1
        self.wanted = "get-up"

    def _watch_getup(self, tick: int, t_s: float, measured: Measured) -> None:
        """While getting up: done once the fall test has passed for getup_settle_s (then the node
        plans the instruction again from where the robot stands); the safe state and the end of the
        run when that has not happened within getup_timeout_s of the fall."""
        self._upright_ticks = 0 if measured.fall.fallen else self._upright_ticks + 1
        if self._upright_ticks >= self.robot.ticks_in(self.config.getup_settle_s):
            self.stats.getups += 1
            self.stats.getup_s.append(round((tick - self._getting_up_since + 1) * self.dt_s, 6))
            self._getting_up_since, self.text, self._resume_text = None, self._resume_text, None
            self.generation += 1
            self.wanted = "instruction"
        elif (tick - self._getting_up_since + 1) * self.dt_s >= self.config.getup_timeout_s:
            self.stats.getup_failures += 1
            self._getting_up_since = None
            self._end_by_fall(f"did not get up within {self.config.getup_timeout_s:g} s of the fall at {self.stats.fell_at_s:.2f} s")

    def _stand_up(self) -> None:
        """The recovery after a fall, at a tick boundary (so no inner tick writes old targets to the
        new pose): the standing pose where the character lay."""
        self.backend.stand_at(*self._stand_up_at)
        self._stand_up_at = None
        self._last_targets = None

    def _read_inputs(self, t_s: float) -> None:
        if self.inputs is None:
            return
        while True:
            try:
                msg = self.inputs.get_nowait()
            except queue.Empty:
                return
            if msg.text is not None and self._getting_up_since is not None:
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
            if self._getting_up_since is not None:
                self._instruction_log(self._resume_text, self.waypoints, t_s)
                continue  # planned once the robot is up
            self.generation += 1
            self.wanted = "instruction" if msg.text is not None else "waypoint"
            self._instruction_log(self.text, self.waypoints, t_s)

    def _collect(self, tick: int, t_s: float) -> None:
        """Planner results -> checked, stamped, offered to the buffer (or counted as rejected)."""
        for result in self.planner.poll():
            if self.inflight is None or result.plan_id != self.inflight.plan_id:
                continue
            latency_ms = (time.perf_counter() - self.inflight_sent_s) * 1e3
            generation, from_hold = self.inflight_generation, self.inflight_from_hold
            self.inflight = None
            self.stats.plan_latency_ms.append(latency_ms)
            self.stats.planner_ms.append(result.planner_ms)
            event = {"plan_id": result.plan_id, "t_s": t_s, "reason": result.reason, "text": result.text,
                     "latency_ms": round(latency_ms, 3), "planner_ms": round(result.planner_ms, 3)}
            if result.error is not None:
                self.stats.plan_errors += 1
                self._plan_event(event, "error", message=result.error)
                self._fault(t_s, "plan_error", result.error)
                continue
            if generation != self.generation:
                self.stats.plans_superseded += 1
                self._plan_event(event, "superseded")
                continue
            bad = bad_frames(result.targets, self.config.limits)
            if bad:
                self.stats.plans_rejected += 1
                self.stats.rejected_frames += bad
                self.wanted = self.wanted or "retry"
                self._plan_event(event, "rejected", bad_frames=bad)
                why = ", ".join(f"{name} {n}" for name, n in frame_problems(result.targets, self.config.limits).items())
                self._fault(t_s, "plan_rejected", f"plan {result.plan_id}: {bad} of {result.targets.frames} frames rejected ({why})")
                continue
            due = max(tick + 1 if self.config.realtime else result.request_tick + self.budget_ticks, tick + 1)
            if from_hold and self.buffer.frame_for(tick) is None:
                # Asked for and awaited holding the standing pose: the character waited where the
                # plan begins, so a late plan is entered as on time, plan_budget_s into it.
                result = dataclasses.replace(result, request_tick=max(result.request_tick, due - self.budget_ticks))
            self.buffer.offer(result, due)
            self._plan_event(event, "received", frames=result.targets.frames, history_frames=result.history_frames,
                             waypoints_xy=[list(w) for w in result.waypoints_xy])

    def _check_planner(self, t_s: float) -> None:
        """Planner crash: restart it (and resend the job), or go safe after too many crashes."""
        if self.planner.alive():
            return
        now = time.monotonic()
        while self._restarts and now - self._restarts[0] > self.config.restart_window_s:
            self._restarts.popleft()
        if len(self._restarts) >= self.config.max_planner_restarts:
            self._go_safe(f"planner crashed {len(self._restarts) + 1} times within {self.config.restart_window_s:g} s")
            return
        self._restarts.append(now)
        self.stats.planner_restarts += 1
        self._fault(t_s, "planner_crash", f"planner worker died; restart {self.stats.planner_restarts}")
        self.planner.restart()
        if self.inflight is not None:
            self.planner.submit(self.inflight)
            self.inflight_sent_s = time.perf_counter()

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
        self.buffer = PlanBuffer()
        self.generation += 1
        self.wanted = None
        self.telemetry.write("plan", {"t_s": round(t_s, 6), "event": "arrived", "waypoints_xy": [list(self.waypoints[0])]})

    def _request(self, tick: int) -> None:
        """Ask for a plan when one is wanted (start, instruction, waypoint, retry) or the plan runs low."""
        if self.inflight is not None or self._stand_up_at is not None or self.arrived:
            return
        if self.wanted is None and self.buffer.pending is None and self.buffer.frames_left(tick) <= self.lead_frames:
            self.wanted = "horizon"
        if (self.wanted is None and self.buffer.pending is None and self.waypoints and self._getting_up_since is None
                and self.goal_replan_ticks is not None
                and tick - self.last_request_tick >= self.goal_replan_ticks):
            self.wanted = "goal"
        if self.wanted is None:
            return
        n = min(tick + 1 - self._history_start_tick, self.config.history_frames)
        order = np.arange(tick - n + 1, tick + 1) % self.config.history_frames
        waypoints = () if self._getting_up_since is not None else tuple(self.waypoints)
        job = PlanJob(plan_id=self.next_plan_id, text=self.text, waypoints_xy=waypoints,
                      history_qpos=self._hist_qpos[order], history_qvel=self._hist_qvel[order], request_tick=tick,
                      seed=self.config.seed + self.next_plan_id, reason=self.wanted, ddim_steps=self.config.ddim_steps)
        self.next_plan_id += 1
        self.last_request_tick = tick
        self.inflight, self.inflight_generation, self.wanted = job, self.generation, None
        self.inflight_from_hold = self.buffer.frame_for(tick) is None
        self.inflight_sent_s = time.perf_counter()
        self.planner.submit(job)
        self.stats.replans += 1
        self.telemetry.write("plan", {"plan_id": job.plan_id, "t_s": (tick + 1) * self.dt_s, "event": "requested",
                                      "reason": job.reason, "text": job.text, "waypoints_xy": [list(w) for w in job.waypoints_xy],
                                      "history_frames": n})

    def _wait_for_due_plan(self, tick: int) -> None:
        """Headless: a plan due now is waited for (up to plan_timeout_s wall; then the planner counts as crashed)."""
        if self.inflight is None or self.safe_reason is not None or tick < self.inflight.request_tick + self.budget_ticks:
            return
        started = time.perf_counter()
        end = started + self.config.plan_timeout_s
        while self.inflight is not None and time.perf_counter() < end and self.safe_reason is None:
            if not self.planner.wait(min(0.05, max(0.0, end - time.perf_counter()))):
                self._check_planner(tick * self.dt_s)
                continue
            self._collect(tick - 1, tick * self.dt_s)
        self.stats.plan_wait_s += time.perf_counter() - started
        if self.inflight is not None and self.safe_reason is None:
            self._fault(tick * self.dt_s, "planner_late", f"no plan {self.config.plan_timeout_s:g} s after it was due; restarting the planner")
            self.planner.close()
            self._check_planner(tick * self.dt_s)

    def _install(self, tick: int) -> None:
        result = self.buffer.install_due(tick)
        if result is not None:
            self.stats.plans_installed += 1
            self.telemetry.write("plan", {"plan_id": result.plan_id, "t_s": tick * self.dt_s, "event": "installed",
                                          "reason": result.reason, "text": result.text, "start_tick": result.start_tick})

    def _go_safe(self, reason: str, already: bool = False) -> None:
        """The safe state: damp (unless the backend is already safe), stop planning, report."""
        if self.safe_reason is not None:
            return
        self.safe_reason = reason
        if not already:
            self.backend.safe(reason)
        self._fault((self.tick + 1) * self.dt_s, "safe_state", reason)
        self.log(f"safe state: {reason}")

    # --- telemetry ------------------------------------------------------------------------------

    def _fault(self, t_s: float, kind: str, message: str) -> None:
        self.telemetry.write("fault", {"t_s": round(t_s, 6), "kind": kind, "message": message})

    def _plan_event(self, event: dict, kind: str, **extra) -> None:
        self.telemetry.write("plan", {**event, "event": kind, **extra})

    def _instruction_log(self, text: str, waypoints: list, t_s: float = 0.0) -> None:
        self.telemetry.write("instruction", {"t_s": round(t_s, 6), "text": text, "waypoints_xy": [list(w) for w in waypoints]})

    def _log_tick(self, tick: int, frame: int | None, targets: np.ndarray, m: Measured, late_us: float | None,
                  policy_us: float | None) -> None:
        plan = self.buffer.active
        self.telemetry.write("tick", {
            "tick": tick, "t_s": round(tick * self.dt_s, 6), "mode": self.mode,
            "plan_id": plan.plan_id if plan is not None and frame is not None else None, "plan_frame": frame,
            "targets_rad": np.round(targets, 5).tolist(), "qpos": np.round(m.qpos, 5).tolist(),
            "qvel": np.round(m.qvel, 4).tolist(), "late_us": None if late_us is None else round(late_us, 1),
            "policy_us": None if policy_us is None else round(policy_us, 1), "fallen": m.fall.fallen,
        })
