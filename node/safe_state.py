"""The node's safe state: once entered (a fall, a fault, a watchdog) the loop writes no more skill
targets and plans no more."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from insactor.node.records import NodeRecords


@dataclass(eq=False)
class SafeState:
    """Whether the node is in the safe state, and why (`reason`; None while it is not)."""

    backend: Any
    records: NodeRecords
    log: Callable[[str], None]
    dt_s: float
    reason: str | None = field(default=None, init=False)

    def enter(self, reason: str, tick: int, already: bool = False) -> None:
        """Enter it during control tick `tick` (the first reason stays): damp the backend (unless it
        is `already` safe), record the fault, say why."""
        if self.reason is not None:
            return
        self.reason = reason
        if not already:
            self.backend.safe(reason)
        self.records.fault((tick + 1) * self.dt_s, "safe_state", reason)
        self.log(f"safe state: {reason}")
