"""Loop statistics: percentiles of per-tick timings (pure; the loop measures, this summarises)."""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["percentile", "summary_us"]


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """The *q*-quantile (0..1) of already sorted values, nearest-rank (no interpolation).

    :raises ValueError: for an empty sequence.
    """
    n = len(sorted_values)
    if n == 0:
        raise ValueError("no values")
    rank = max(1, math.ceil(q * n))
    return float(sorted_values[min(n, rank) - 1])


def summary_us(values_s: Sequence[float]) -> dict[str, float | None]:
    """``{"p50", "p99", "p999", "max", "n"}`` of durations given in seconds, in microseconds.

    Empty input gives ``None`` values (and ``n = 0``).
    """
    if not values_s:
        return {"p50": None, "p99": None, "p999": None, "max": None, "n": 0}
    v = sorted(values_s)
    return {
        "p50": percentile(v, 0.50) * 1e6,
        "p99": percentile(v, 0.99) * 1e6,
        "p999": percentile(v, 0.999) * 1e6,
        "max": v[-1] * 1e6,
        "n": len(v),
    }
