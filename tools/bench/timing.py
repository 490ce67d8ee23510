"""Timing loops for ``canrig bench``: ``time.perf_counter_ns`` around plain loops, best of N.

Every measured function is called in a tight ``for`` loop of *number* calls; one *repeat* is one
such loop, sized by :func:`calibrate` to take about :attr:`TimingPlan.target_ns`. The result is
the best (smallest) repeat divided by *number*: the least-disturbed estimate on a shared machine,
as :mod:`timeit` recommends. Contenders are measured round-robin, one repeat each in turn, so a
burst of load elsewhere on the machine hits all of them alike. The loop itself (about 15 ns per
call on this machine) is included in every figure, which slightly understates large ratios.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["FULL", "QUICK", "TimingPlan", "best_per_call_ns", "calibrate"]


@dataclass(frozen=True)
class TimingPlan:
    """How hard to measure.

    :ivar repeat: repeats per contender (the best one counts).
    :ivar target_ns: duration of one repeat (ns), reached by calibrating the call count.
    """

    repeat: int
    target_ns: int


#: ``--quick``: 7 repeats of about 2 ms per contender.
QUICK = TimingPlan(repeat=7, target_ns=2_000_000)
#: The full bench: 25 repeats of about 4 ms per contender (many short repeats find the quiet
#: moments of a shared machine better than a few long ones).
FULL = TimingPlan(repeat=25, target_ns=4_000_000)


def _loop_ns(fn: Callable[[Any], Any], arg: Any, number: int) -> int:
    perf = time.perf_counter_ns
    t0 = perf()
    for _ in range(number):
        fn(arg)
    return perf() - t0


def calibrate(fn: Callable[[Any], Any], arg: Any, target_ns: int) -> int:
    """Number of calls of ``fn(arg)`` that takes about *target_ns* (doubling, as timeit.autorange)."""
    number = 1
    while True:
        elapsed = _loop_ns(fn, arg, number)
        if elapsed >= target_ns / 4 or number >= 1 << 24:
            return max(1, int(number * target_ns / max(elapsed, 1)))
        number *= 2


def best_per_call_ns(contenders: Mapping[str, tuple[Callable[[Any], Any], Any]], plan: TimingPlan) -> dict[str, float]:
    """Best-of-``plan.repeat`` time per call (ns) of each ``name: (fn, arg)``, measured round-robin."""
    numbers = {name: calibrate(fn, arg, plan.target_ns) for name, (fn, arg) in contenders.items()}
    best = {name: float("inf") for name in contenders}
    for _ in range(plan.repeat):
        for name, (fn, arg) in contenders.items():
            best[name] = min(best[name], _loop_ns(fn, arg, numbers[name]) / numbers[name])
    return best
