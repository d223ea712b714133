"""Fall monitoring and recovery: the fall test against what the plan itself calls for, then the
safe state and the end of the run, a get-up, or (simulation only) a reset onto the feet."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from insactor.controller.skill_features import heading
from insactor.node.backends import Measured
from insactor.node.config import FallRecovery
from insactor.node.goals import GoalTracker
from insactor.node.history import StateHistory
from insactor.node.messages import PlanReason
from insactor.node.part import NodePart
from insactor.node.plan_scheduler import PlanScheduler


@dataclass(eq=False)
class FallMonitor(NodePart):
    """Watches every measurement for a fall and runs the recovery of `config.recover`; `ended_run`
    once a fall (or a failed get-up) has ended the run."""

    goals: GoalTracker
    plans: PlanScheduler
    history: StateHistory
    ended_run: bool = field(default=False, init=False)
    _getting_up_since: int | None = field(default=None, init=False)
    _upright_ticks: int = field(default=0, init=False)
    _stand_up_at: tuple[np.ndarray, float] | None = field(default=None, init=False)

    @property
    def reset_pending(self) -> bool:
        """Whether a reset onto the feet waits for the next tick (no plan is asked for until then)."""
        return self._stand_up_at is not None

    def take_reset(self) -> tuple[np.ndarray, float] | None:
        """The root (x, y) and heading to stand the character at, once, at the start of the tick after a
        fall with the reset recovery; None otherwise."""
        pose, self._stand_up_at = self._stand_up_at, None
        return pose

    def watch(self, tick: int, t_s: float, measured: Measured, frame: int | None) -> None:
        """The measurement of control tick `tick` (node time `t_s` at its end), the plan tracking
        `frame`: a get-up in progress watched, or a fall the plan does not call for handled."""
        if self._getting_up_since is not None:
            self._watch_getup(tick, measured)
        elif measured.fall.fallen and not self._posture_planned(measured, frame):
            self._fell(tick, t_s, measured)

    def _posture_planned(self, measured: Measured, frame: int | None) -> bool:
        """Whether the plan being tracked calls for the fallen-looking pose: each part of the fall
        test that the measured pose breaks (pelvis low, torso tilted) is broken by the plan itself
        within `planned_posture_window_s` of the tracked frame (the body lags its plan)."""
        plan = self.plans.buffer.active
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
        self.records.fault(t_s, "fall", what)
        if self.config.recover is None or self.safe.reason is not None:
            self._end_run(what, tick)
        elif self.config.recover is FallRecovery.GET_UP:
            self._start_getup(tick, measured)
        else:
            self._stand_up_at = (measured.qpos[:2].copy(), heading(measured.qpos))
            self.history.restart(tick + 1)
            self.plans.drop_plans(PlanReason.RESET)

    def _end_run(self, why: str, tick: int) -> None:
        self.safe.enter(why, tick)
        self.ended_run = True

    def _start_getup(self, tick: int, measured: Measured) -> None:
        """Plan a get-up from the fallen state (the executed history, the fall included), lying face
        up or face down by where the root's forward axis points, with no waypoint."""
        w, x, y, z = measured.qpos[3:7]
        face_up = 2.0 * (x * z - w * y) > 0.0  # the world z of the root's forward (x) axis
        self._getting_up_since, self._upright_ticks = tick, 0
        self.goals.detour(self.config.getup_texts[0 if face_up else 1])
        self.plans.drop_plans(PlanReason.GET_UP)

    def _watch_getup(self, tick: int, measured: Measured) -> None:
        """While getting up: done once the fall test has passed for getup_settle_s (then the node
        plans the instruction again from where the robot stands); the safe state and the end of the
        run when that has not happened within getup_timeout_s of the fall."""
        self._upright_ticks = 0 if measured.fall.fallen else self._upright_ticks + 1
        if self._upright_ticks >= self.robot.ticks_in(self.config.getup_settle_s):
            self.stats.getups += 1
            self.stats.getup_s.append(round((tick - self._getting_up_since + 1) * self.robot.control_dt_s, 6))
            self._getting_up_since = None
            self.goals.end_detour()
            self.plans.supersede(PlanReason.INSTRUCTION)
        elif (tick - self._getting_up_since + 1) * self.robot.control_dt_s >= self.config.getup_timeout_s:
            self.stats.getup_failures += 1
            self._getting_up_since = None
            self.goals.end_detour()
            self._end_run(f"did not get up within {self.config.getup_timeout_s:g} s of the fall at {self.stats.fell_at_s:.2f} s", tick)
