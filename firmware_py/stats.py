"""Loop statistics: percentiles of per-tick timings (pure; the loop measures, this summarises).

:class:`Histogram` is what the real-time loop keeps (bounded memory, exact to 0.1 us below 10 ms);
:func:`summary_us` summarises a list exactly (tests, short sequences).
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence

__all__ = ["Histogram", "percentile", "summary_us"]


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


class Histogram:
    """Durations counted in fixed-width bins: bounded memory however long the run, percentiles
    exact to the bin width.

    Two tiers: bins of :attr:`fine_s` (0.1 us) up to :attr:`split_s` (10 ms), then bins of
    :attr:`coarse_s` (100 us) up to :attr:`top_s` (10 s); beyond that a value is counted in an
    overflow bin. The smallest and largest values and the count are kept exactly. A percentile is
    reported as the upper edge of the bin holding the nearest-rank value, so it is at most one bin
    width above the exact nearest-rank percentile and never below it (and never above the exact
    maximum). Negative values (a clock that went backwards) count in the first bin.

    Memory: about 0.8 MB per histogram (two arrays of 32-bit counters), whatever the duration.
    """

    fine_s = 1e-7
    split_s = 1e-2
    coarse_s = 1e-4
    top_s = 10.0

    def __init__(self) -> None:
        self._nf = round(self.split_s / self.fine_s)
        self._nc = round((self.top_s - self.split_s) / self.coarse_s)
        self._fine = array("I", bytes(4 * self._nf))
        self._coarse = array("I", bytes(4 * self._nc))
        self._inv_fine = 1.0 / self.fine_s
        self._inv_coarse = 1.0 / self.coarse_s
        self.overflow = 0
        self.n = 0
        self.min = math.inf
        self.max = -math.inf

    def add(self, value_s: float) -> None:
        """Count one duration (s)."""
        self.n += 1
        if value_s > self.max:
            self.max = value_s
        if value_s < self.min:
            self.min = value_s
        i = int(value_s * self._inv_fine)
        if i < self._nf:
            self._fine[i if i > 0 else 0] += 1
            return
        j = int((value_s - self.split_s) * self._inv_coarse)
        if j < self._nc:
            self._coarse[j] += 1
        else:
            self.overflow += 1

    def percentile(self, q: float) -> float:
        """The *q*-quantile (0..1), nearest rank, as the upper edge of its bin (s; see the class).

        :raises ValueError: when nothing was counted.
        """
        if self.n == 0:
            raise ValueError("no values")
        rank = min(self.n, max(1, math.ceil(q * self.n)))
        seen = 0
        for i, c in enumerate(self._fine):
            if c:
                seen += c
                if seen >= rank:
                    return min((i + 1) * self.fine_s, self.max)  # never above the exact maximum
        for j, c in enumerate(self._coarse):
            if c:
                seen += c
                if seen >= rank:
                    return min(self.split_s + (j + 1) * self.coarse_s, self.max)
        return self.max

    def summary_us(self) -> dict[str, float | None]:
        """The keys of :func:`summary_us`: ``p50``, ``p99``, ``p999``, ``max`` (exact) and ``n``."""
        if self.n == 0:
            return {"p50": None, "p99": None, "p999": None, "max": None, "n": 0}
        # bin edges are multiples of 0.1 us: rounding to 0.1 us only removes the float noise of the product
        return {
            "p50": round(self.percentile(0.50) * 1e6, 1),
            "p99": round(self.percentile(0.99) * 1e6, 1),
            "p999": round(self.percentile(0.999) * 1e6, 1),
            "max": self.max * 1e6,
            "n": self.n,
        }
