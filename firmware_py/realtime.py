"""The real-time loop: SYNC k leaves at ``t0 + k * period`` on the monotonic clock.

Per tick: wait for the deadline (sleep, then spin: :class:`~firmware_py.scheduler.Scheduler`),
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
received), ``compute`` (last feedback frame in to last command frame out).
"""

from __future__ import annotations

import gc
import os
import time
from typing import Any

from dbc.rt import enter_sched_fifo
from firmware_py.errors import DriveFault
from firmware_py.loop import ControlLoop
from firmware_py.scheduler import Overrun, RealtimeParams, Scheduler
from firmware_py.stats import summary_us

__all__ = ["RealtimeLoop"]


class RealtimeLoop(ControlLoop):
    """Fixed-rate loop against wall time. Extra keyword argument: ``realtime`` (:class:`RealtimeParams`);
    the injected ``clock`` should be ``time.perf_counter`` or another monotonic clock."""

    def __init__(self, *args: Any, realtime: RealtimeParams | None = None,
                 sleep=time.sleep, **kwargs: Any) -> None:
        kwargs.setdefault("clock", time.perf_counter)
        super().__init__(*args, **kwargs)
        self.rt = realtime or RealtimeParams()
        self.scheduler = Scheduler(self.period_s, spin_s=self.rt.spin_us * 1e-6, policy=self.rt.overrun,
                                   tolerance=self.rt.late_tolerance, clock=self.clock, sleep=sleep)
        self.lateness: list[float] = []
        self.roundtrip: list[float] = []
        self.compute: list[float] = []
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
            try:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass

    def _housekeeping(self, budget_s: float) -> None:
        if self.sink is not None:
            self.sink.service(budget_s)

    def _run_ticks(self) -> None:
        sched, clock, sup = self.scheduler, self.clock, self.supervisor
        lateness, roundtrip, compute = self.lateness, self.roundtrip, self.compute
        try:
            sched.start(clock() + 2 * self.period_s)
            k = 0
            while k < self.ticks:
                lateness.append(sched.wait(sched.deadline(k), self._housekeeping))
                t_sync = clock()
                self._begin_tick(k)
                next_deadline = sched.deadline(k + 1)
                ok = self._pump_until(self._feedback_complete, sched.latest_start(k + 1))
                t_in = clock()
                if self._complete_tick(k, ok):
                    t_out = clock()
                    roundtrip.append(t_in - t_sync)
                    compute.append(t_out - t_in)
                    if t_out > next_deadline:
                        self.late_commands_sent += 1
                else:
                    self.missed_feedback += 1
                self._report_progress(k)
                try:
                    k = sched.next_tick(k, clock())
                except Overrun as exc:
                    sup.fault("overrun", k, detail=str(exc))
                    raise DriveFault(str(exc)) from None
        finally:
            self.result.deadline_misses = sched.misses + self.missed_feedback

    def statistics(self) -> dict[str, Any]:
        """Loop statistics for ``metrics.json`` (``loop``)."""
        return {
            "lateness_us": summary_us(self.lateness),
            "compute_us": summary_us(self.compute),
            "roundtrip_us": summary_us(self.roundtrip),
            "skipped_ticks": self.scheduler.misses,
            "late_starts": self.scheduler.late_starts,
            "missed_feedback": self.missed_feedback,
            "late_commands_sent": self.late_commands_sent,
            "overrun_policy": self.rt.overrun,
            "spin_us": self.rt.spin_us,
            "sched_fifo": self.sched_fifo,
            **({"sched_fifo_error": self.sched_fifo_error} if self.sched_fifo_error else {}),
        }
