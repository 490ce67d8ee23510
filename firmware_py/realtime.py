"""The real-time loop: SYNC k leaves at ``t0 + k * period`` on the monotonic clock.

Per tick: wait for the deadline (sleep, then spin: :class:`~canrig.firmware_py.scheduler.Scheduler`),
send SYNC k, wait for the tick's feedback until the next deadline, run the application and send
the commands. A tick whose feedback has not arrived by the latest start of the next tick (its
deadline plus ``late_tolerance`` periods) holds the last command and counts as a deadline miss;
more than ``[controller] hold_ticks`` such ticks in a row fault the run. A tick that
cannot start by its latest start is handled by the overrun policy (default ``skip``: never burst).

The garbage collector stays out of the loop: a full collection, then ``gc.freeze()`` and
``gc.disable()`` before start-up, ``gc.enable()`` after the shut-down. Optionally the loop runs
under SCHED_FIFO; it always sleeps before it spins, so RT throttling never kicks in.

Statistics per tick (seconds, summarised in microseconds in :attr:`LoopResult.loop`):
``lateness`` (SYNC sent minus its deadline), ``roundtrip`` (SYNC sent to the last feedback frame
received), ``compute`` (last feedback frame in to last command frame out). They are counted in
fixed-width histograms (:class:`~canrig.firmware_py.stats.Histogram`: 0.1 us bins below 10 ms),
so memory does not grow with the run and the percentiles are exact to the bin width.

Who stalled: :class:`~canrig.firmware_py.hold.StallWatch` reads the loop's clock as each SYNC goes out;
when the run faults (a SYNC-loss EMCY, ``feedback_lost``) just after a gap between SYNCs longer than a
running controller leaves (:func:`~canrig.firmware_py.hold.stall_allowance_periods`), the fault reported first is
``controller_stalled`` with how long; a ``feedback_lost`` of a controller that was on time names the
round trips before it. The deadline misses are also counted per window of ticks
(:data:`MISS_WINDOWS`: where in the run they fall), and :mod:`canrig.runtime.hoststats` says what the
host did meanwhile (steal, run-queue waits).

With ``hops`` (a :class:`~canrig.runtime.hops.HopLog`), each tick also marks :data:`CONTROLLER_HOPS`
on the loop's clock: woken for the deadline, SYNC sent, feedback decoded, command sent
(``canrig hops`` joins them with the bus hub's and the rig's marks).
"""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import itertools
import os
import time
from collections.abc import Callable
from typing import Any

from canrig.firmware_py.errors import DriveFault
from canrig.firmware_py.hold import StallWatch, stall_allowance_periods
from canrig.firmware_py.loop import ControlLoop
from canrig.firmware_py.scheduler import Overrun, RealtimeParams, Scheduler
from canrig.firmware_py.stats import Histogram
from canrig.runtime.faults import FaultReason
from canrig.runtime.hops import HopLog
from canrig.runtime.hoststats import HostSample, host_delta
from canrig.runtime.rt import enter_sched_fifo

__all__ = ["CONTROLLER_HOPS", "MISS_WINDOWS", "PROGRESS_PERIOD_S", "RealtimeLoop", "miss_window"]

#: The controller's hops per tick (``canrig hops``).
CONTROLLER_HOPS = ("wake", "sync_sent", "fb_decoded", "cmd_sent")
#: Where the tick windows of ``loop.misses_by_window`` start (the last one is open-ended): finer
#: near the start of the run, where the drives start answering SYNCs.
MISS_WINDOWS = (0, 10, 40, 100, 400, 1000, 4000, 10000, 40000, 100000)


def miss_window(k: int) -> str:
    """The ``misses_by_window`` key of tick *k*: ``"a-b"`` (ticks a to b, both included) or ``"a-"``."""
    for lo, hi in itertools.pairwise(MISS_WINDOWS):
        if k < hi:
            return f"{lo}-{hi - 1}"
    return f"{MISS_WINDOWS[-1]}-"


#: Real time: progress is reported, and ``should_abort`` polled, this often (s of run time) unless
#: ``progress_every`` is given: every 250 ticks at 1 kHz, every 12 at 50 Hz (not every 5 s).
PROGRESS_PERIOD_S = 0.25


class RealtimeLoop(ControlLoop):
    """Fixed-rate loop against wall time. Extra keyword argument: ``realtime`` (:class:`RealtimeParams`);
    the injected ``clock`` should be ``time.perf_counter`` or another monotonic clock. Without
    ``progress_every``, progress and ``should_abort`` come every :data:`PROGRESS_PERIOD_S` of run time."""

    LOCKSTEP = False

    def __init__(
        self,
        *args: Any,
        realtime: RealtimeParams | None = None,
        sleep: Callable[[float], None] = time.sleep,
        hops: HopLog | None = None,
        **kwargs: Any,
    ) -> None:
        kwargs.setdefault("clock", time.perf_counter)
        kwargs.setdefault("progress_every", max(1, round(kwargs["rate_hz"] * PROGRESS_PERIOD_S)))
        super().__init__(*args, **kwargs)
        self.rt = realtime or RealtimeParams()
        self.scheduler = Scheduler(
            self.period_s,
            spin_s=self.rt.spin_us * 1e-6,
            policy=self.rt.overrun,
            tolerance=self.rt.late_tolerance,
            clock=self.clock,
            sleep=sleep,
        )
        self.lateness = Histogram()
        self.roundtrip = Histogram()
        self.compute = Histogram()
        self.hops = hops
        #: Ticks without a fresh command (feedback missing or rejected): each is a deadline miss.
        self.missed_feedback = 0
        self.late_commands_sent = 0
        self.sched_fifo = False
        self.sched_fifo_error: str | None = None
        #: gaps between SYNCs on the loop's clock, round trips (who stalled, when the run faults)
        self.stalls = StallWatch(self.period_s, stall_allowance_periods(self.params.hold_ticks) * self.period_s)
        #: deadline misses (skipped ticks, ticks without fresh feedback) per window of ticks
        self.misses_by_window: dict[str, int] = {}
        self._host_start: HostSample | None = None
        self._host: dict[str, Any] | None = None

    def _prepare(self) -> None:
        """Before start-up: SCHED_FIFO (if asked), a full collection, then freeze and disable GC."""
        prio = self.rt.sched_fifo_priority
        if prio:  # refused (not root, no CAP_SYS_NICE): run on under CFS and say so in the stats
            self.sched_fifo_error = enter_sched_fifo(prio)
            self.sched_fifo = self.sched_fifo_error is None
        gc.collect()
        gc.freeze()
        gc.disable()
        self._host_start = HostSample.read()

    def _release(self) -> None:
        """After the shut-down (so sorting the timings never delays the drives' last SYNC):
        the statistics, then GC and scheduling back to normal."""
        if self._host_start is not None:
            self._host = host_delta(self._host_start, HostSample.read())
        self.result.loop = self.statistics()
        gc.enable()
        gc.unfreeze()
        if self.sched_fifo:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))

    def _housekeeping(self, budget_s: float) -> None:
        if self.sink is not None:
            self.sink.service(budget_s)

    def _miss(self, k: int, n: int = 1) -> None:
        key = miss_window(k)
        self.misses_by_window[key] = self.misses_by_window.get(key, 0) + n

    def _run_ticks(self) -> None:
        try:
            self._ticks()
        except DriveFault:
            faults = self.supervisor.faults
            first = faults[0] if faults else None
            stall = self.stalls.judge(self.clock(), first)
            if stall is not None:
                faults.insert(0, stall)
            elif first is not None and first.reason is FaultReason.FEEDBACK_LOST:
                faults[0] = dataclasses.replace(first, detail=f"{first.detail}; {self.stalls.roundtrips_text()}")
            raise

    def _ticks(self) -> None:
        sched, clock, sup, stalls = self.scheduler, self.clock, self.supervisor, self.stalls
        lateness, roundtrip, compute = self.lateness.add, self.roundtrip.add, self.compute.add
        on_sync, on_fresh = stalls.on_sync, stalls.on_fresh
        mark = self.hops.mark if self.hops is not None else None
        try:
            sched.start(clock() + 2 * self.period_s)
            k = 0
            while k < self.ticks:
                lateness(sched.wait(sched.deadline(k), self._housekeeping))
                t_sync = clock()
                on_sync(k, t_sync)
                self._begin_tick(k)
                if mark is not None:
                    mark(0, k, t_sync)
                    mark(1, k, clock())
                next_deadline = sched.deadline(k + 1)
                ok = self._pump_until(self._feedback_complete, sched.latest_start(k + 1))
                t_in = clock()
                if self._complete_tick(k, ok):
                    t_out = clock()
                    roundtrip(t_in - t_sync)
                    on_fresh(t_in - t_sync)
                    compute(t_out - t_in)
                    if mark is not None:
                        mark(2, k, t_in)
                        mark(3, k, t_out)
                    if t_out > next_deadline:
                        self.late_commands_sent += 1
                else:
                    self.missed_feedback += 1
                    self._miss(k)
                self._report_progress(k)
                before = sched.misses
                try:
                    k_next = sched.next_tick(k, clock())
                except Overrun as exc:
                    self._miss(k + 1)
                    sup.fault(FaultReason.OVERRUN, k, detail=str(exc))
                    raise DriveFault(str(exc)) from None
                if sched.misses != before:
                    self._miss(k + 1, sched.misses - before)
                k = k_next
        finally:
            self.result.deadline_misses = sched.misses + self.missed_feedback

    def statistics(self) -> dict[str, Any]:
        """Loop statistics for ``metrics.json`` (``loop``)."""
        return {
            "lateness_us": self.lateness.summary_us(),
            "compute_us": self.compute.summary_us(),
            "roundtrip_us": self.roundtrip.summary_us(),
            "skipped_ticks": self.scheduler.misses,
            "late_starts": self.scheduler.late_starts,
            "missed_feedback": self.missed_feedback,
            "late_commands_sent": self.late_commands_sent,
            "overrun_policy": self.rt.overrun,
            "spin_us": self.rt.spin_us,
            "sched_fifo": self.sched_fifo,
            **({"sched_fifo_error": self.sched_fifo_error} if self.sched_fifo_error else {}),
            "misses_by_window": dict(self.misses_by_window),
            "largest_sync_gap_us": round(1e6 * self.stalls.largest_gap_s, 1),
            "largest_sync_gap_tick": self.stalls.largest_gap_tick,
            "sync_gaps_over_allowance": self.stalls.stalls,
            "sync_gap_allowance_us": round(1e6 * self.stalls.allowance_s, 1),
            "host": self._host,
        }
