"""Pacing of a paced run: the deadline of every tick, its lateness, and the overrun-storm watchdog."""

from __future__ import annotations

import collections
from dataclasses import dataclass, field

from insactor.node.part import NodePart
from insactor.sim.pacing import DeadlineClock


@dataclass(eq=False)
class TickPacer(NodePart):
    """Waits for tick deadlines (paced runs; headless runs do not wait), counts how late each tick
    starts, and puts the node in the safe state when too many skill ticks start late."""

    _overruns: collections.deque[bool] = field(init=False)

    def __post_init__(self) -> None:
        self._overruns = collections.deque(maxlen=self.config.overrun_storm[1])

    def clock(self, period_s: float) -> DeadlineClock | None:
        """The deadline clock of a paced run (None headless)."""
        return DeadlineClock(period_s, spin_s=self.config.spin_ms / 1e3, keep_lateness=False) if self.config.realtime else None

    def wait_inner_tick(self, clock: DeadlineClock | None) -> float | None:
        """Wait for the next deadline of `clock`; how late it was reached (us), None headless."""
        if clock is None:
            return None
        late_us = clock.wait() * 1e6
        self.stats.inner_late.add(late_us)
        if late_us > 0.5e6 * clock.period_s:
            self.stats.inner_missed += 1
        return late_us

    def wait_skill_tick(self, clock: DeadlineClock | None, tick: int) -> float | None:
        """Wait for the deadline of skill tick `tick`: lateness as for an inner tick, counted as a
        skill tick's too; a skill tick more than half a period late is an overrun, and too many
        overruns in the window (`config.overrun_storm`) are the safe state."""
        late_us = self.wait_inner_tick(clock)
        if late_us is None:
            return None
        self.stats.loop_late.add(late_us)
        overrun = late_us > 0.5e6 * self.robot.control_dt_s
        self.stats.missed_deadlines += int(overrun)
        self._overruns.append(overrun)
        count, window = self.config.overrun_storm
        if sum(self._overruns) >= count and self.safe.reason is None:
            self.safe.enter(f"overrun storm: {sum(self._overruns)} of the last {window} skill ticks started more than half a period late", tick)
        return late_us
