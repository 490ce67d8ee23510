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

With ``hops`` (a :class:`~canrig.runtime.hops.HopLog`), each tick also marks :data:`CONTROLLER_HOPS`
on the loop's clock: woken for the deadline, SYNC sent, feedback decoded, command sent
(``canrig hops`` joins them with the bus hub's and the rig's marks).
"""

from __future__ import annotations

import contextlib
import gc
import os
import time
from collections.abc import Callable
from typing import Any

from canrig.firmware_py.errors import DriveFault
from canrig.firmware_py.loop import ControlLoop
from canrig.firmware_py.scheduler import Overrun, RealtimeParams, Scheduler
from canrig.firmware_py.stats import Histogram
from canrig.runtime.faults import FaultReason
from canrig.runtime.hops import HopLog
from canrig.runtime.rt import enter_sched_fifo

__all__ = ["CONTROLLER_HOPS", "RealtimeLoop"]

#: The controller's hops per tick (``canrig hops``).
CONTROLLER_HOPS = ("wake", "sync_sent", "fb_decoded", "cmd_sent")


class RealtimeLoop(ControlLoop):
    """Fixed-rate loop against wall time. Extra keyword argument: ``realtime`` (:class:`RealtimeParams`);
    the injected ``clock`` should be ``time.perf_counter`` or another monotonic clock."""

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

    def _prepare(self) -> None:
        """Before start-up: SCHED_FIFO (if asked), a full collection, then freeze and disable GC."""
        prio = self.rt.sched_fifo_priority
        if prio:  # refused (not root, no CAP_SYS_NICE): run on under CFS and say so in the stats
            self.sched_fifo_error = enter_sched_fifo(prio)
            self.sched_fifo = self.sched_fifo_error is None
        gc.collect()
        gc.freeze()
        gc.disable()

    def _release(self) -> None:
        """After the shut-down (so sorting the timings never delays the drives' last SYNC):
        the statistics, then GC and scheduling back to normal."""
        self.result.loop = self.statistics()
        gc.enable()
        gc.unfreeze()
        if self.sched_fifo:
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))

    def _housekeeping(self, budget_s: float) -> None:
        if self.sink is not None:
            self.sink.service(budget_s)

    def _run_ticks(self) -> None:
        sched, clock, sup = self.scheduler, self.clock, self.supervisor
        lateness, roundtrip, compute = self.lateness.add, self.roundtrip.add, self.compute.add
        mark = self.hops.mark if self.hops is not None else None
        try:
            sched.start(clock() + 2 * self.period_s)
            k = 0
            while k < self.ticks:
                lateness(sched.wait(sched.deadline(k), self._housekeeping))
                t_sync = clock()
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
                    compute(t_out - t_in)
                    if mark is not None:
                        mark(2, k, t_in)
                        mark(3, k, t_out)
                    if t_out > next_deadline:
                        self.late_commands_sent += 1
                else:
                    self.missed_feedback += 1
                self._report_progress(k)
                try:
                    k = sched.next_tick(k, clock())
                except Overrun as exc:
                    sup.fault(FaultReason.OVERRUN, k, detail=str(exc))
                    raise DriveFault(str(exc)) from None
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
        }
