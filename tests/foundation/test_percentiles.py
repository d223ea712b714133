"""The one percentile summary: p50, p99 and max of a list, rounded on request, None for no values."""

import numpy as np

from insactor.percentiles import percentile_summary

VALUES = [float(v) for v in range(101)]
"""0, 1, ..., 100: the q-th percentile is q."""


def test_the_summary_is_p50_p99_and_max():
    assert percentile_summary(VALUES) == {"p50": 50.0, "p99": 99.0, "max": 100.0}


def test_digits_round_every_figure():
    assert percentile_summary([0.1234, 0.5678, 0.9999], digits=2) == {"p50": 0.57, "p99": 0.99, "max": 1.0}


def test_other_percentiles_and_no_max():
    assert percentile_summary(VALUES, percentiles=(50, 90), with_max=False) == {"p50": 50.0, "p90": 90.0}


def test_no_values_give_no_summary():
    assert percentile_summary([]) is None and percentile_summary(np.array([])) is None
