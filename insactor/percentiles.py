"""The percentile summary of timings and errors that reports and benchmarks print: {"p50", "p99", "max"}."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def percentile_summary(values: Sequence[float] | np.ndarray, digits: int | None = None, percentiles: tuple[int, ...] = (50, 99),
                       with_max: bool = True) -> dict[str, float] | None:
    """{"p50": ..., "p99": ...} of `values` (a key "p<q>" per entry of `percentiles`), then "max" when
    `with_max`, each rounded to `digits` decimals (None: as computed); None when there are no values."""
    if len(values) == 0:
        return None
    a = np.asarray(values, dtype=float)
    summary = {f"p{q}": float(np.percentile(a, q)) for q in percentiles}
    if with_max:
        summary["max"] = float(a.max())
    return summary if digits is None else {k: round(v, digits) for k, v in summary.items()}
