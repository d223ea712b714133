"""Stop signals (SIGINT, SIGTERM, SIGHUP) turned into one stop request that every phase of a run honours.

While a `StopSignals` is entered, a signal never raises where the run cannot stop cleanly: it is
recorded (`received`, the first signal's name), and the control loop's safety layer damps, turns
torque off and closes at its next read. Inside an `interruptible()` block (connecting, the arm
prompt, waiting for the first plan: nothing is powered yet) it raises `StopRequested` at once.
A second signal during the shutdown is recorded like the first, so it cannot skip the torque-off.
"""

from __future__ import annotations

import contextlib
import select
import signal
import sys
from typing import Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
PROMPT_POLL_S = 0.1
"""How often `ask` looks at the stop request while it waits for a line."""


class StopRequested(Exception):
    """A stop signal arrived in (or before) an interruptible phase; the message is the signal's name."""


class StopSignals:
    """The stop request of one run; a context manager that installs the handlers and restores them."""

    def __init__(self) -> None:
        self.received: str | None = None
        self._interruptible = False
        self._previous: dict = {}

    @property
    def requested(self) -> bool:
        """Whether a stop was requested."""
        return self.received is not None

    def request(self, name: str) -> None:
        """Record a stop request (what a signal does; also for a caller that stops the run itself)."""
        if self.received is None:
            self.received = name

    def __enter__(self) -> StopSignals:
        global _active
        self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        _active = self
        return self

    def __exit__(self, *exc) -> None:
        global _active
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}
        _active = None

    @contextlib.contextmanager
    def interruptible(self) -> Iterator[None]:
        """Within the block a stop signal raises StopRequested (also on entry, when one came before,
        and on leaving, when code in the block swallowed the handler's exception)."""
        if self.received is not None:
            raise StopRequested(self.received)
        self._interruptible = True
        try:
            yield
        finally:
            self._interruptible = False
        if self.received is not None:
            raise StopRequested(self.received)

    def ask(self, prompt: str) -> str | None:
        """Write `prompt` to stdout and wait for a line on stdin; the line without its newline, or
        None when stdin closed. A stop request while waiting raises StopRequested, also where the
        handler's exception is lost (`input()` swallows one raised while it flushes stderr)."""
        print(prompt, end="", flush=True)
        while not select.select([sys.stdin], [], [], PROMPT_POLL_S)[0]:
            if self.received is not None:
                raise StopRequested(self.received)
        line = sys.stdin.readline()
        if self.received is not None:
            raise StopRequested(self.received)
        return line.rstrip("\n") if line else None

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Within the block a stop signal is only recorded, also inside an interruptible block (for a
        step that must not be cut half-way, like writing a child's start-up data); an interruptible
        block raises StopRequested on leaving it."""
        interruptible, self._interruptible = self._interruptible, False
        try:
            yield
        finally:
            self._interruptible = interruptible
        if interruptible and self.received is not None:
            raise StopRequested(self.received)

    def _handle(self, signum: int, _frame) -> None:
        self.request(signal.Signals(signum).name)
        if self._interruptible:
            self._interruptible = False
            raise StopRequested(self.received)


_active: StopSignals | None = None
"""The entered StopSignals of this process, if any (signal handlers are process-wide)."""


@contextlib.contextmanager
def stop_held() -> Iterator[None]:
    """The entered StopSignals' `held()` block, or a plain block when none is entered."""
    if _active is None:
        yield
    else:
        with _active.held():
            yield
