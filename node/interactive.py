"""`--interactive`: new instructions and waypoints typed while the node runs.

One line each: `wp X,Y` (or `waypoint X,Y`) adds a waypoint, `quit` ends the run, anything else
is a new instruction. A daemon thread blocks on stdin (outside the interpreter lock while it waits)
and hands lines to the loop through a queue that the loop drains without waiting."""

from __future__ import annotations

import queue
import sys
import threading
from typing import IO

from insactor.node.messages import Instruction


def parse_line(line: str) -> Instruction | None:
    """The instruction a typed line means; None for `quit`; raises ValueError for a bad waypoint."""
    text = line.strip()
    if text in ("quit", "q", "exit"):
        return None
    head, _, rest = text.partition(" ")
    if head in ("wp", "waypoint"):
        x, y = (float(v) for v in rest.split(","))
        return Instruction(None, ((x, y),), add_waypoints=True)
    return Instruction(text)


class InteractiveInput:
    """Reads `stream` on a thread; `queue` has the instructions, `stopped` is set by `quit` or end of input."""

    def __init__(self, stream: IO[str] = sys.stdin, echo=print):
        self.queue: queue.SimpleQueue[Instruction] = queue.SimpleQueue()
        self.stopped = threading.Event()
        self._stream = stream
        self._echo = echo
        threading.Thread(target=self._read, daemon=True, name="insactor-stdin").start()

    def _read(self) -> None:
        for line in self._stream:
            if not line.strip():
                continue
            try:
                msg = parse_line(line)
            except ValueError:
                self._echo(f"not a waypoint (write: wp X,Y): {line.strip()!r}")
                continue
            if msg is None:
                break
            self.queue.put(msg)
        self.stopped.set()
