"""The sha256 of a file as manifests record it: "sha256:<64 hex digits>"."""

from __future__ import annotations

import hashlib
from pathlib import Path

SHA256_PREFIX = "sha256:"


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes, as "sha256:<hex>"."""
    return SHA256_PREFIX + hashlib.sha256(Path(path).read_bytes()).hexdigest()


def matches_sha256(path: Path, recorded: str) -> bool:
    """Whether a file's bytes hash to `recorded`, written as `file_sha256` writes it or as the bare hex
    digits (the form the committed skill manifests record)."""
    return file_sha256(path) in (recorded, SHA256_PREFIX + recorded)
