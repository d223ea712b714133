"""Fixed-rate pacing: sleep to absolute deadlines, spin the last fraction of a millisecond, count lateness."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from insactor.percentiles import percentile_summary

SPIN_S = 0.0005
"""The last part of each wait is spent spinning on perf_counter instead of sleeping."""


@dataclass
class DeadlineClock:
    """Paces a loop at `period_s` on absolute deadlines (no drift) and records how late each tick
    starts (`keep_lateness` False: only returns it, for loops that run for hours)."""

    period_s: float
    spin_s: float = SPIN_S
    keep_lateness: bool = True
    start_s: float = field(default_factory=time.perf_counter)
    ticks: int = 0
    lateness_s: list[float] = field(default_factory=list)

    def wait(self) -> float:
        """Block until the next tick's deadline; return how late (s) the tick starts."""
        deadline = self.start_s + self.ticks * self.period_s
        remaining = deadline - time.perf_counter()
        if remaining > self.spin_s:
            time.sleep(remaining - self.spin_s)
        while time.perf_counter() < deadline:
            pass
        late = time.perf_counter() - deadline
        if self.keep_lateness:
            self.lateness_s.append(late)
        self.ticks += 1
        return late

    def missed(self, fraction_of_period: float = 0.5) -> int:
        """Ticks that started later than `fraction_of_period` of a period after their deadline."""
        return int(np.sum(np.asarray(self.lateness_s) > fraction_of_period * self.period_s))

    def lateness_percentiles_us(self) -> dict[str, float] | None:
        """p50 and p99 of the tick lateness in microseconds (None before the first tick)."""
        return percentile_summary(np.asarray(self.lateness_s) * 1e6, with_max=False)
