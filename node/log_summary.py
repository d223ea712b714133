"""`insactor log summary FILE.mcap`: what a node run did, read back from its telemetry.

Reads the file front to back, so a file cut short by a kill, or corrupted, is read up to its last
whole record (a chunk that fails to decompress or a record that does not parse ends the reading,
and the summary says the file is incomplete); reports instructions, plans (by reason and outcome),
faults, tick completeness (missing tick numbers) and timing percentiles. A file that does not open
with the header insactor writes is refused."""

from __future__ import annotations

import collections
import json
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.records import Header
from mcap.stream_reader import StreamReader
from zstandard import ZstdError

from insactor.errors import UserError
from insactor.percentiles import percentile_summary


@dataclass
class LogSummary:
    """The figures of one telemetry file."""

    path: str
    complete: bool = True
    messages: int = 0
    ticks: int = 0
    first_tick: int | None = None
    last_tick: int | None = None
    missing_ticks: int = 0
    modes: dict[str, int] = field(default_factory=dict)
    instructions: list[dict] = field(default_factory=list)
    plans: dict[str, int] = field(default_factory=dict)
    plan_reasons: dict[str, int] = field(default_factory=dict)
    plan_latency_ms: dict[str, float] | None = None
    faults: dict[str, int] = field(default_factory=dict)
    fault_messages: list[str] = field(default_factory=list)
    loop_late_us: dict[str, float] | None = None
    policy_us: dict[str, float] | None = None
    run: dict | None = None

    def as_json(self) -> dict:
        """The summary as a JSON-ready dict."""
        return dict(self.__dict__)


def _check_header(f, path: Path) -> None:
    """UserError unless the file opens with the MCAP header insactor writes (library "insactor")."""
    try:
        header = next(iter(StreamReader(f).records), None)
    except (McapError, EOFError, ValueError, ZstdError, RuntimeError):
        header = None
    if not isinstance(header, Header) or header.library != "insactor":
        raise UserError(f"{path}: not an insactor telemetry log (its MCAP header is missing, corrupted or another writer's)")


def summarize_log(path: Path) -> LogSummary:
    """Read a node telemetry file and summarise it."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such file")
    out = LogSummary(str(path))
    ticks, late, policy, latency = [], [], [], []
    modes: collections.Counter = collections.Counter()
    plans: collections.Counter = collections.Counter()
    reasons: collections.Counter = collections.Counter()
    faults: collections.Counter = collections.Counter()
    with open(path, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise UserError(f"{path}: not an MCAP file (bad magic)")
        f.seek(0)
        _check_header(f, path)
        f.seek(0)
        try:
            for _schema, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.messages += 1
                body = json.loads(message.data)
                topic = channel.topic.rsplit("/", 1)[-1]
                if topic == "tick":
                    ticks.append(body["tick"])
                    modes[body["mode"]] += 1
                    if body["late_us"] is not None:
                        late.append(body["late_us"])
                    if body["policy_us"] is not None:
                        policy.append(body["policy_us"])
                elif topic == "plan":
                    plans[body["event"]] += 1
                    if body["event"] == "requested":
                        reasons[body["reason"]] += 1
                    if body["event"] in ("received", "rejected", "superseded"):
                        latency.append(body["latency_ms"])
                elif topic == "instruction":
                    out.instructions.append({"t_s": body["t_s"], "text": body["text"], "waypoints_xy": body["waypoints_xy"]})
                elif topic == "fault":
                    faults[body["kind"]] += 1
                    if len(out.fault_messages) < 20:
                        out.fault_messages.append(f"{body['t_s']:.2f} s {body['kind']}: {body['message']}")
                elif topic == "summary":
                    out.run = body
        except (McapError, EOFError, ValueError, KeyError, TypeError, ZstdError, RuntimeError):
            out.complete = False
    if ticks:
        out.ticks, out.first_tick, out.last_tick = len(ticks), min(ticks), max(ticks)
        out.missing_ticks = out.last_tick - out.first_tick + 1 - len(set(ticks))
    out.modes, out.plans, out.plan_reasons, out.faults = dict(modes), dict(plans), dict(reasons), dict(faults)
    out.plan_latency_ms, out.loop_late_us, out.policy_us = (percentile_summary(v, digits=3) for v in (latency, late, policy))
    return out


def format_summary(s: LogSummary) -> str:
    """The summary as lines of text."""
    lines = [f"{s.path}: {s.messages} messages" + ("" if s.complete else " (file ends early: the run did not finish; read up to its last flush)")]
    lines.append(f"ticks: {s.ticks} (ticks {s.first_tick}..{s.last_tick}, {s.missing_ticks} missing); modes: "
                 + ", ".join(f"{k} {v}" for k, v in sorted(s.modes.items())))
    lines.append(f"instructions: {len(s.instructions)}")
    for ins in s.instructions[:10]:
        wps = " via " + " ".join(f"({x:g}, {y:g})" for x, y in ins["waypoints_xy"]) if ins["waypoints_xy"] else ""
        lines.append(f"  {ins['t_s']:8.2f} s  {ins['text']!r}{wps}")
    if len(s.instructions) > 10:
        lines.append(f"  ... and {len(s.instructions) - 10} more")
    lines.append("plans: " + ", ".join(f"{k} {v}" for k, v in sorted(s.plans.items())) + "; requested for: "
                 + ", ".join(f"{k} {v}" for k, v in sorted(s.plan_reasons.items())))
    if s.plan_latency_ms:
        lines.append(f"plan latency (request to receipt) ms: p50 {s.plan_latency_ms['p50']}, p99 {s.plan_latency_ms['p99']}, max {s.plan_latency_ms['max']}")
    lines.append("faults: " + (", ".join(f"{k} {v}" for k, v in sorted(s.faults.items())) or "none"))
    lines.extend(f"  {m}" for m in s.fault_messages)
    if s.loop_late_us:
        lines.append(f"loop lateness us: p50 {s.loop_late_us['p50']}, p99 {s.loop_late_us['p99']}, max {s.loop_late_us['max']}")
    else:
        lines.append("loop lateness: not paced (headless)")
    if s.policy_us:
        lines.append(f"policy us: p50 {s.policy_us['p50']}, p99 {s.policy_us['p99']}, max {s.policy_us['max']}")
    if s.run:
        fell = f"fell at {s.run['fell_at_s']:.2f} s" if s.run.get("fell") else "did not fall"
        lines.append(f"run: {s.run['controller']}, {s.run['ticks']} ticks, {fell}, safe state: {s.run.get('safe_state')}")
    return "\n".join(lines)
