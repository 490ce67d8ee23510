"""Fixed-rate scheduling against absolute deadlines (the real-time mode's clock).

Tick ``k`` is due at ``t0 + k * period`` on a monotonic clock — never "sleep(period)", so
jitter never accumulates. :meth:`Scheduler.wait` sleeps until ``spin_s`` before the deadline and
spins the rest (sleep alone wakes ~65 us late at p50 on these machines; sleep-then-spin < 1 us at
p99).

A tick that can start within ``tolerance`` (a fraction of the period) after its deadline runs at
once, late (the rig integrates by SYNC count, so a late SYNC does not change the physics; the
lateness is in the statistics). A tick that cannot is *missed*, and the overrun policy decides:

- ``skip`` (default): drop the missed deadlines and resume at the next one still in the future;
  the SYNC counter jumps by the periods that passed, so the drive integrates the real elapsed time.
  Never bursts.
- ``delay``: run the late tick now and shift every later deadline by the lateness (the time base
  slips; no tick is dropped).
- ``fault``: stop the run with a fault at the first miss.

Clock and sleep are injected: the tests drive it with a fake clock.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from canrig.runtime.configfile import require
from canrig.runtime.errors import CanrigError

__all__ = ["OVERRUN_POLICIES", "Overrun", "RealtimeParams", "Scheduler"]

OVERRUN_POLICIES = ("skip", "delay", "fault")


@dataclass(frozen=True)
class RealtimeParams:
    """Table ``[controller.realtime]``."""

    #: Spin (busy-wait) this long before each deadline after sleeping (us).
    spin_us: float = 200.0
    #: What to do after a missed deadline: ``skip``, ``delay`` or ``fault``.
    overrun: str = "skip"
    #: Run the loop (and the rig and bus-server processes it starts) under SCHED_FIFO at this priority
    #: (1..99; 0 = off). Without root or CAP_SYS_NICE the request is refused and the run goes on
    #: under normal scheduling, which loop.sched_fifo_error reports.
    sched_fifo_priority: int = 10
    #: A tick may start (and its feedback arrive) this fraction of a period after its deadline
    #: before it counts as missed.
    late_tolerance: float = 0.5

    def __post_init__(self) -> None:
        require(0.0 <= self.spin_us <= 5000.0, "spin_us", self.spin_us, "must be in [0, 5000] us")
        require(
            self.overrun in OVERRUN_POLICIES, "overrun", self.overrun, f"must be one of {', '.join(OVERRUN_POLICIES)}"
        )
        require(
            0 <= self.sched_fifo_priority <= 99,
            "sched_fifo_priority",
            self.sched_fifo_priority,
            "must be in 0..99 (0 = normal scheduling)",
        )
        require(0.0 <= self.late_tolerance < 1.0, "late_tolerance", self.late_tolerance, "must be in [0, 1) periods")


class Overrun(CanrigError):
    """A deadline was missed under the ``fault`` policy."""


class Scheduler:
    """Absolute-deadline tick scheduler.

    :param period_s: tick period (s), > 0.
    :param spin_s: spin this long before each deadline (s), >= 0.
    :param policy: one of :data:`OVERRUN_POLICIES`.
    :param tolerance: how late (fraction of the period) a tick may start before it is missed.
    :param clock: monotonic clock (s).
    :param sleep: sleep function (s).
    """

    def __init__(
        self,
        period_s: float,
        *,
        spin_s: float = 200e-6,
        policy: str = "skip",
        tolerance: float = 0.5,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s = {period_s}: must be > 0")
        if policy not in OVERRUN_POLICIES:
            raise ValueError(f"policy = {policy!r}: must be one of {', '.join(OVERRUN_POLICIES)}")
        self.period_s = period_s
        self.spin_s = spin_s
        self.policy = policy
        self.tolerance_s = tolerance * period_s
        self.clock = clock
        self.sleep = sleep
        self.t0 = 0.0
        #: Deadlines missed (ticks skipped under ``skip``, late ticks otherwise).
        self.misses = 0
        #: Ticks that started late but within the tolerance.
        self.late_starts = 0

    def start(self, t0: float | None = None) -> None:
        """Tick 0 is due at *t0* (default: now)."""
        self.t0 = self.clock() if t0 is None else t0
        self.misses = 0
        self.late_starts = 0

    def deadline(self, k: int) -> float:
        """When tick *k* is due."""
        return self.t0 + k * self.period_s

    def wait(self, deadline: float, idle: Callable[[float], None] | None = None) -> float:
        """Sleep, then spin, until *deadline*; returns the lateness (s, >= 0 unless woken early).

        :param idle: called as ``idle(time_left_s)`` before sleeping, for housekeeping that fits.
        """
        clock = self.clock
        if idle is not None:
            left = deadline - clock()
            if left > self.spin_s:
                idle(left - self.spin_s)
        left = deadline - clock()
        if left > self.spin_s:
            self.sleep(left - self.spin_s)
        while clock() < deadline:
            pass
        return clock() - deadline

    def latest_start(self, k: int) -> float:
        """The last moment tick *k* may start without being missed."""
        return self.deadline(k) + self.tolerance_s

    def next_tick(self, k: int, now: float) -> int:
        """The tick to run after tick *k*, given the time *now* it finished.

        :raises Overrun: under the ``fault`` policy if tick k+1 can no longer start in time.
        """
        nxt = k + 1
        due = self.deadline(nxt)
        if now <= due:
            return nxt
        if now <= due + self.tolerance_s:
            self.late_starts += 1
            return nxt
        if self.policy == "fault":
            self.misses += 1
            raise Overrun(f"tick {k} finished {1e6 * (now - due):.0f} us after the deadline of tick {nxt}")
        if self.policy == "delay":
            self.misses += 1
            self.t0 += now - due
            return nxt
        # skip: resume at the first deadline still ahead
        ahead = math.floor((now - self.t0) / self.period_s) + 1
        self.misses += ahead - nxt
        return ahead
