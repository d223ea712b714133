"""argparse value types shared by every subcommand: they reject bad numbers and unusable paths with
a one-line message, before anything runs."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

MAX_COUNT = 10_000_000
"""The largest count any option takes (ticks, steps, episodes, ...): beyond it no run here ends."""
MAX_SECONDS = 86_400.0
"""The longest run `--seconds` asks for (a day)."""
MAX_SEED = 2**32 - 1
"""Seeds are 32-bit unsigned (numpy's and MuJoCo's generators)."""


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _whole(text: str, lo: int, hi: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"must be from {lo} to {hi}, got {value}")
    return value


def finite_float(text: str) -> float:
    """Any finite number (no nan, no inf)."""
    return _number(text)


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def duration_s(text: str) -> float:
    """Seconds of a run: a finite number > 0 and at most MAX_SECONDS."""
    value = positive_float(text)
    if value > MAX_SECONDS:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_SECONDS:g} s (a day), got {text}")
    return value


def positive_int(text: str) -> int:
    """A whole number from 1 to MAX_COUNT."""
    return _whole(text, 1, MAX_COUNT)


def nonnegative_int(text: str) -> int:
    """A whole number from 0 to MAX_COUNT."""
    return _whole(text, 0, MAX_COUNT)


def seed(text: str) -> int:
    """A random seed: a whole number from 0 to MAX_SEED."""
    return _whole(text, 0, MAX_SEED)


def cpu(text: str) -> int:
    """A CPU this process may run on (os.sched_getaffinity)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    allowed = sorted(os.sched_getaffinity(0))
    if value not in allowed:
        raise argparse.ArgumentTypeError(f"CPU {value} is not one this process may use ({', '.join(map(str, allowed))})")
    return value


def waypoint(text: str) -> tuple[float, float]:
    """World x,y in metres, both finite (e.g. 2.5,-1)."""
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres (e.g. 2.5,-1), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"waypoint must be finite, got {text!r}")
    return x, y


def output_file(text: str) -> Path:
    """A file the run may create or overwrite: its folder exists and is writable, and the path is
    not a folder (a file that exists must be writable)."""
    path = Path(text)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
    if folder.exists() and not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: {folder} is a file, not a folder")
    if not folder.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{text}: not writable")
    return path


def output_dir(text: str) -> Path:
    """A folder the run may create or write into: a writable folder, or a path whose nearest existing
    parent is a writable folder."""
    path = Path(text)
    existing = path
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder" if existing == path else f"{text}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK):
        raise argparse.ArgumentTypeError(f"{text}: {existing} is not writable")
    return path
