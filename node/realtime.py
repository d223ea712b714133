"""Scheduling for paced runs: CPU affinity and SCHED_FIFO when the system permits them."""

from __future__ import annotations

import os

FIFO_PRIORITY = 50
"""SCHED_FIFO priority of the control thread (1..99)."""


def prepare_realtime(cpu: int | None) -> list[str]:
    """Pin the process to `cpu` (if given) and ask for SCHED_FIFO; one note per thing not permitted."""
    notes = []
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except (OSError, ValueError) as exc:
            notes.append(f"note: cannot pin to CPU {cpu} ({exc}); running unpinned")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
    except (PermissionError, OSError) as exc:
        notes.append(f"note: SCHED_FIFO not permitted ({exc.strerror or exc}); the loop runs at normal priority "
                     "(grant CAP_SYS_NICE or an rtprio limit for real-time priority)")
    return notes


def restore_normal_scheduling() -> None:
    """Back to SCHED_OTHER (after a paced run, in processes that go on with other work)."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
