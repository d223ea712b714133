"""The node's settings: rates, planning budget and lead, watchdog limits, plan validation limits."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from insactor.errors import UserError
from insactor.robot import RobotConfig
from insactor.sim.pacing import SPIN_S

PLANNER_MODES = ("process", "thread")


@dataclass(frozen=True)
class PlanLimits:
    """What a plan frame may hold; a plan with any frame outside these is rejected and counted.

    These are ranges, not plausibility: frame-to-frame jumps of a diffused plan's root pass, so the
    node runs with the model it has."""

    min_root_height_m: float = -0.2
    max_root_height_m: float = 2.5
    max_body_distance_m: float = 2.0
    max_root_travel_m: float = 25.0


class FallRecovery(enum.Enum):
    """What the node does after a fall instead of damping and ending the run."""

    GET_UP = "get-up"
    RESET = "reset"


@dataclass(frozen=True)
class NodeConfig:
    """How the node runs.

    - `inner_hz`: rate of the inner loop that interpolates PD targets between skill ticks (None:
      the robot config's `write_hz`, or one write per skill tick); a whole multiple of the skill rate.
    - `plan_budget_s`: headless runs install a requested plan this much simulated time after the
      request (waiting for it if need be), so a headless run does not depend on the machine's speed;
      paced runs install a plan as soon as it arrives.
    - `replan_lead_s`: replan when the running plan has this little left.
    - `goal_replan_s`: while a waypoint is pending, also replan this often (None: only at the
      lead), so each new plan sets off toward the goal from where the character really is.
    - `history_frames`: executed states sent with every request (the planner inpaints at most a
      quarter of its plan).
    - `waypoint_reach_m`: a waypoint this close to the root counts as reached (the next one becomes
      the goal; the last stays the goal of later plans).
    - `arrive_m`: this close to the last waypoint the character has arrived: plans are dropped and
      it stands there until new input (None: it goes on planning toward the waypoint).
      Both in the planner's character's metres: a robot's are these times `sim.standing.size_scale`.
    - `planned_posture_window_s`: a fallen-looking pose is no fall while the plan itself has it
      (a crawl, a cartwheel) within this much of the tracked frame (None: the fall test alone).
    - `max_planner_restarts` within `restart_window_s`: planner crashes beyond that -> safe state.
    - `overrun_storm`: (overruns, window ticks): that many late skill ticks within the window -> safe state.
    - `plan_timeout_s`: a headless run waits at most this long (wall) for a due plan, then counts
      the planner as crashed.
    - `recover`: after a fall, instead of damping and ending the run, get up (`FallRecovery.GET_UP`:
      plan a get-up from the fallen state with `getup_texts` (lying face up, face down), execute it
      and go on with the instruction once the robot has stood `getup_settle_s`; not up within
      `getup_timeout_s`: the safe state and the end of the run) or, in simulation only, put the
      character back on its feet where it lies (`FallRecovery.RESET`, an evaluation option).
    - `spin_ms`: paced runs busy-wait this last part of every wait for a deadline instead of
      sleeping; raise it where the kernel wakes a sleeper late (a VM: docs/node.md, "Spin").
    """

    planner_mode: str = "process"
    inner_hz: float | None = None
    plan_budget_s: float = 0.2
    replan_lead_s: float = 2.0
    goal_replan_s: float | None = None
    history_frames: int = 49
    max_planner_restarts: int = 3
    restart_window_s: float = 60.0
    overrun_storm: tuple[int, int] = (10, 30)
    plan_timeout_s: float = 30.0
    waypoint_reach_m: float = 0.5
    arrive_m: float | None = 0.3
    planned_posture_window_s: float | None = 0.5
    ddim_steps: int | None = None
    seed: int = 0
    realtime: bool = False
    recover: FallRecovery | None = None
    getup_texts: tuple[str, str] = ("a person gets up from lying on the back", "a person gets up from lying face down")
    getup_timeout_s: float = 5.0
    getup_settle_s: float = 0.5
    spin_ms: float = SPIN_S * 1e3
    limits: PlanLimits = field(default_factory=PlanLimits)

    def __post_init__(self) -> None:
        if self.planner_mode not in PLANNER_MODES:
            raise UserError(f"planner mode must be one of {', '.join(PLANNER_MODES)}, got {self.planner_mode!r}")
        if self.history_frames < 1:
            raise UserError(f"history_frames must be >= 1, got {self.history_frames}")
        if self.goal_replan_s is not None and self.goal_replan_s <= self.plan_budget_s:
            raise UserError(f"goal_replan_s must be longer than plan_budget_s ({self.plan_budget_s} s), got {self.goal_replan_s}")
        if self.spin_ms < 0:
            raise UserError(f"--spin-ms must be >= 0, got {self.spin_ms:g}")
        if self.planned_posture_window_s is not None and self.planned_posture_window_s < 0:
            raise UserError(f"planned_posture_window_s must be >= 0, got {self.planned_posture_window_s}")
        if self.arrive_m is not None and self.arrive_m <= 0:
            raise UserError(f"arrive_m must be positive, got {self.arrive_m}")
        if self.plan_budget_s < 0 or self.replan_lead_s <= 0:
            raise UserError(f"plan_budget_s must be >= 0 and replan_lead_s > 0, got {self.plan_budget_s}, {self.replan_lead_s}")

    def write_hz(self, robot: RobotConfig) -> float:
        """The rate targets are written at: `inner_hz`, else the robot's `write_hz`, else its control rate."""
        return self.inner_hz or robot.write_hz or robot.control_hz

    def inner_ratio(self, robot: RobotConfig) -> int:
        """Inner ticks per skill tick (1 without an inner loop); checks it fits the robot's rates
        (`RobotConfig.write_hz` checks the config's own when it is loaded)."""
        if self.inner_hz is None:
            return robot.writes_per_tick
        ratio = self.inner_hz / robot.control_hz
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            raise UserError(f"--inner-hz must be a whole multiple of the {robot.control_hz:g} Hz skill rate, got {self.inner_hz:g}")
        ratio = int(round(ratio))
        if robot.physics_substeps % ratio:
            raise UserError(
                f"--inner-hz {self.inner_hz:g}: {ratio} inner ticks per skill tick do not divide the {robot.physics_substeps} physics substeps"
            )
        return ratio

    def check_spin(self, robot: RobotConfig) -> None:
        """The spin may take at most half the paced loop's period (the inner loop's, if any): a loop
        that busy-waits nearly always starves the planner and its own pipe threads on a shared core."""
        hz = self.write_hz(robot)
        if self.spin_ms > 0.5e3 / hz:
            raise UserError(f"--spin-ms {self.spin_ms:g} is more than half the loop period ({1e3 / hz:.2f} ms at {hz:g} Hz)")
