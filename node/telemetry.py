"""Telemetry: every tick, plan, instruction and fault of a node run into an MCAP file.

Channels use JSON messages with JSON-schema schemas (Foxglove and the `mcap` CLI read them):
`/insactor/tick`, `/insactor/plan`, `/insactor/instruction`, `/insactor/fault`, `/insactor/summary`.
Log time is the wall clock (ns since the epoch); every message also carries the node's time `t_s`.
The writer finishes its chunk and flushes the file at least every `FLUSH_INTERVAL_S`, so a killed
run loses at most the last second; `insactor log summary` reads a file cut short like that too.
A file that cannot be written is refused when it is opened (UserError, before the run starts); a
write that fails later (a full disk) stops the recording, keeps the run going and is kept in `error`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from insactor.errors import UserError

FLUSH_INTERVAL_S = 1.0
"""Longest wall time between flushes to the file."""

TOPICS = {
    "tick": ("insactor.Tick", ["tick", "t_s", "mode", "plan_id", "plan_frame", "targets_rad", "qpos", "qvel", "late_us", "policy_us"]),
    "plan": ("insactor.Plan", ["plan_id", "t_s", "event", "reason", "text"]),
    "instruction": ("insactor.Instruction", ["t_s", "text", "waypoints_xy"]),
    "fault": ("insactor.Fault", ["t_s", "kind", "message"]),
    "summary": ("insactor.Summary", ["t_s"]),
}


def _schema(name: str, required: list[str]) -> bytes:
    return json.dumps({"title": name, "type": "object", "required": required}).encode()


class McapTelemetry:
    """Writes a node run to an MCAP file."""

    records = True
    """Whether messages are kept (the loop builds per-tick messages only for telemetry that keeps them)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.error: str | None = None
        """Why recording stopped (a write failed), or None."""
        try:
            self._file = open(self.path, "wb")
            self._writer = Writer(self._file, compression=CompressionType.ZSTD)
            self._writer.start(profile="", library="insactor")
            self._channels = {}
            for topic, (name, required) in TOPICS.items():
                schema_id = self._writer.register_schema(name=name, encoding="jsonschema", data=_schema(name, required))
                self._channels[topic] = self._writer.register_channel(f"/insactor/{topic}", message_encoding="json",
                                                                      schema_id=schema_id)
            self._file.flush()
        except OSError as exc:
            raise UserError(f"--log {self.path}: cannot write it ({exc.strerror or exc})") from None
        self._sequence = 0
        self._last_flush_s = time.monotonic()
        self.messages = 0

    def write(self, topic: str, message: dict[str, Any]) -> None:
        """One message on `/insactor/<topic>`; flushes when a second has passed since the last flush."""
        if self.error is not None:
            return
        now_ns = time.time_ns()
        self._sequence += 1
        self._recording(lambda: self._writer.add_message(self._channels[topic], log_time=now_ns,
                                                         data=json.dumps(message).encode(), publish_time=now_ns,
                                                         sequence=self._sequence))
        self.messages += 1
        if time.monotonic() - self._last_flush_s >= FLUSH_INTERVAL_S:
            self.flush()

    def flush(self) -> None:
        """Finish the chunk in progress and flush it to the file."""
        self._recording(lambda: (self._writer.flush(), self._file.flush()))
        self._last_flush_s = time.monotonic()

    def close(self) -> None:
        """Write the summary section and close the file."""
        self._recording(self._writer.finish)
        try:
            self._file.close()
        except OSError as exc:
            self.error = self.error or f"{self.path}: {exc.strerror or exc}"

    def _recording(self, action) -> None:
        """Run a write; a failure stops the recording (kept in `error`) instead of the run."""
        if self.error is not None:
            return
        try:
            action()
        except OSError as exc:
            self.error = f"{self.path}: {exc.strerror or exc}"


class NullTelemetry:
    """No telemetry (no --log)."""

    path = None
    messages = 0
    error = None
    records = False

    def write(self, topic: str, message: dict[str, Any]) -> None:
        """Drop the message."""

    def flush(self) -> None:
        """Nothing to flush."""

    def close(self) -> None:
        """Nothing to close."""
