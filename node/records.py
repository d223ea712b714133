"""The node's telemetry records: every tick, plan event, instruction and fault, each with its fixed
keys (`insactor log summary` and the tests read them back)."""

from __future__ import annotations

from typing import Any

import numpy as np

from insactor.node.backends import Measured
from insactor.node.messages import PlanJob, PlanResult


class NodeRecords:
    """Writes the node's messages to a telemetry sink (`McapTelemetry`, `NullTelemetry`)."""

    def __init__(self, telemetry: Any):
        self.telemetry = telemetry

    @property
    def keeps_ticks(self) -> bool:
        """Whether the sink keeps messages (per-tick messages are built only then)."""
        return self.telemetry.records

    def instruction(self, text: str, waypoints: list, t_s: float = 0.0) -> None:
        """An instruction taken (its text and the waypoints pending after it)."""
        self.telemetry.write("instruction", {"t_s": round(t_s, 6), "text": text, "waypoints_xy": [list(w) for w in waypoints]})

    def fault(self, t_s: float, kind: str, message: str) -> None:
        """A fault of kind `kind` (a fall, a planner crash, the safe state, ...)."""
        self.telemetry.write("fault", {"t_s": round(t_s, 6), "kind": kind, "message": message})

    def requested(self, job: PlanJob, t_s: float) -> None:
        """A plan asked of the planner."""
        self.telemetry.write("plan", {"plan_id": job.plan_id, "t_s": t_s, "event": "requested", "reason": job.reason.value,
                                      "text": job.text, "waypoints_xy": [list(w) for w in job.waypoints_xy],
                                      "history_frames": len(job.history_qpos)})

    def answered(self, result: PlanResult, t_s: float, latency_ms: float, event: str, **extra: Any) -> None:
        """What became of a plan the planner answered: `event` is received, error, superseded or rejected."""
        self.telemetry.write("plan", {"plan_id": result.plan_id, "t_s": t_s, "reason": result.reason.value, "text": result.text,
                                      "latency_ms": round(latency_ms, 3), "planner_ms": round(result.planner_ms, 3),
                                      "event": event, **extra})

    def installed(self, result: PlanResult, t_s: float) -> None:
        """A plan made the active one."""
        self.telemetry.write("plan", {"plan_id": result.plan_id, "t_s": t_s, "event": "installed", "reason": result.reason.value,
                                      "text": result.text, "start_tick": result.start_tick})

    def arrived(self, t_s: float, waypoint: tuple[float, float]) -> None:
        """The character arrived at its last waypoint (the plans are dropped)."""
        self.telemetry.write("plan", {"t_s": round(t_s, 6), "event": "arrived", "waypoints_xy": [list(waypoint)]})

    def tick(self, tick: int, t_s: float, mode: str, plan_id: int | None, frame: int | None, targets: np.ndarray,
             measured: Measured, late_us: float | None, policy_us: float | None) -> None:
        """One skill tick: mode, the plan frame steered toward, the targets written and the state measured."""
        self.telemetry.write("tick", {
            "tick": tick, "t_s": round(t_s, 6), "mode": mode, "plan_id": plan_id, "plan_frame": frame,
            "targets_rad": np.round(targets, 5).tolist(), "qpos": np.round(measured.qpos, 5).tolist(),
            "qvel": np.round(measured.qvel, 4).tolist(), "late_us": None if late_us is None else round(late_us, 1),
            "policy_us": None if policy_us is None else round(policy_us, 1), "fallen": measured.fall.fallen,
        })
