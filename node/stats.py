"""A node run's counters and its bounded-memory latency statistics (fixed histograms, so hour-long
runs do not grow)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FINE_US = 2000
"""Below this (us) the histogram has 1 us bins; above it 100 us bins up to `MAX_US`."""

MAX_US = 2_000_000


class LatencyHistogram:
    """Counts of durations in microseconds; percentiles are bin upper edges (1 us resolution below 2 ms)."""

    def __init__(self):
        self.edges_us = np.concatenate([np.arange(1, FINE_US + 1, dtype=float), np.arange(FINE_US + 100, MAX_US + 1, 100, dtype=float)])
        self.counts = np.zeros(len(self.edges_us) + 1, dtype=np.int64)
        self.n = 0
        self.max_us = 0.0

    def add(self, value_us: float) -> None:
        """Count one duration."""
        self.counts[int(np.searchsorted(self.edges_us, value_us))] += 1
        self.n += 1
        self.max_us = max(self.max_us, value_us)

    def percentile(self, q: float) -> float | None:
        """The q-th percentile (us), None before the first value; values past the last bin give the maximum."""
        if self.n == 0:
            return None
        k = int(np.searchsorted(np.cumsum(self.counts), np.ceil(q / 100.0 * self.n)))
        return float(self.edges_us[k]) if k < len(self.edges_us) else self.max_us

    def summary(self) -> dict[str, float] | None:
        """{p50, p99} in us, None before the first value."""
        if self.n == 0:
            return None
        return {"p50": self.percentile(50), "p99": self.percentile(99)}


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
