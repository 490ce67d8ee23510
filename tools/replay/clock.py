"""Time during replay: a virtual clock, and the real-time scheduler fed from the trace.

:class:`VirtualClock` is the controller loop's clock during replay: it stands still while the
trace has frames for the controller and moves only when the loop waits for something the trace
does not offer yet (then the loop's own watchdogs and deadlines decide, as on the bus) or when the
real-time scheduler waits for a deadline.

:class:`ReplayScheduler` is the real :class:`~canrig.firmware_py.scheduler.Scheduler` with two
changes: waiting for a deadline takes no wall time, and after each tick it decides on a time
chosen from the trace. The recorded decision (the next SYNC's tick, or the stop) was taken at some
moment between the loop's last frame of the tick and its next frame; the scheduler tries the
moments in that window where its policy can change its mind (every deadline and latest start in
it) and takes the first at which the *real* policy (``skip``, ``delay`` or ``fault``, with the
replayed configuration's period and tolerance) decides as recorded. If none does, the
configuration no longer allows the recorded decision: the scheduler decides as the policy says at
the start of the window, and the replay shows the difference as a divergence in timing.

:class:`ReplayRealtimeLoop` is :class:`~canrig.firmware_py.realtime.RealtimeLoop` on that
scheduler, without its real-time regime (no SCHED_FIFO, garbage collector untouched).
"""

from __future__ import annotations

import copy
import math
from typing import Any

from canrig.firmware_py.realtime import RealtimeLoop
from canrig.firmware_py.scheduler import Overrun, Scheduler
from canrig.tools.replay.timeline import END, FAULT, Timeline

__all__ = ["ReplayRealtimeLoop", "ReplayScheduler", "VirtualClock"]


class VirtualClock:
    """The loop's clock during replay (s): still unless advanced."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def advance(self, dt_s: float) -> None:
        """Let *dt_s* seconds pass."""
        self.now += dt_s

    def advance_to(self, t_s: float) -> None:
        """Move to *t_s* if that is later."""
        if t_s > self.now:
            self.now = t_s


class ReplayScheduler(Scheduler):
    """The scheduler of a replayed real-time run (module docstring).

    :param timeline: the recorded decisions.
    :param clock: the replay's clock.
    :param slack_s: how far outside the recorded window a decision time may lie (time stamps
        are rounded, and another node's clock is not the controller's).
    """

    def __init__(
        self,
        period_s: float,
        *,
        policy: str,
        tolerance: float,
        clock: VirtualClock,
        timeline: Timeline,
        slack_s: float,
    ) -> None:
        super().__init__(period_s, spin_s=0.0, policy=policy, tolerance=tolerance, clock=clock, sleep=clock.advance)
        self.vclock = clock
        self.timeline = timeline
        self.slack_s = slack_s
        self.offset = 0.0
        #: Ticks after which the configuration could not make the recorded decision.
        self.unmatched: list[int] = []

    def start(self, t0: float | None = None) -> None:
        super().start(t0)
        self.offset = self.t0 - self.timeline.base  # trace time + offset = this clock's time

    def wait(self, deadline: float, idle: Any = None) -> float:
        """Be at *deadline* (no wall time passes)."""
        self.vclock.advance_to(deadline)
        return 0.0

    def _try(self, k: int, now: float) -> int | str:
        probe = copy.copy(self)
        try:
            return Scheduler.next_tick(probe, k, now)
        except Overrun:
            return FAULT

    def _candidates(self, k: int, lo: float, hi: float) -> list[float]:
        p, tol = self.period_s, self.tolerance_s
        points = {lo, hi} if math.isfinite(hi) else {lo}
        due = self.deadline(k + 1)
        marks = [due, due + tol]
        if math.isfinite(hi):
            first = max(k + 2, math.floor((lo - self.t0) / p))
            last = math.floor((hi - self.t0) / p) + 1
            marks += [self.t0 + j * p for j in range(first, min(last, first + 100_000) + 1)]
        eps = 1e-9
        for m in marks:
            points.update((m - eps, m + eps))
        return sorted(x for x in points if lo <= x <= hi)

    def next_tick(self, k: int, now: float) -> int:
        """The recorded next tick if this policy could have chosen it, else its own choice.

        :raises Overrun: where the ``fault`` policy stops (recorded, or the policy's own choice).
        """
        rec = self.timeline.after(k)
        if rec is None:
            return super().next_tick(k, now)
        lo = max(self.vclock(), rec.lo + self.offset - self.slack_s)
        hi = max(lo, rec.hi + self.offset + self.slack_s)
        want = rec.outcome
        for c in self._candidates(k, lo, hi):
            got = self._try(k, c)
            if got == want or (want == END and got != FAULT):
                self.vclock.advance_to(c)
                return super().next_tick(k, c)
        if isinstance(want, int) or want in (END, FAULT):
            self.unmatched.append(k)
        start = max(self.vclock(), rec.lo + self.offset)
        self.vclock.advance_to(start)
        return super().next_tick(k, start)


class ReplayRealtimeLoop(RealtimeLoop):
    """:class:`RealtimeLoop` on a :class:`ReplayScheduler` (keyword argument ``timeline`` and
    ``slack_s``; ``clock`` must be the :class:`VirtualClock`)."""

    def __init__(self, *args: Any, timeline: Timeline, slack_s: float, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        assert isinstance(self.clock, VirtualClock)
        self.scheduler = ReplayScheduler(
            self.period_s,
            policy=self.rt.overrun,
            tolerance=self.rt.late_tolerance,
            clock=self.clock,
            timeline=timeline,
            slack_s=slack_s,
        )
        self.replay_scheduler = self.scheduler
        #: Fresh commands that left after the next tick's deadline, by the trace's time stamps
        #: (what the recorded loop counted as ``late_commands_sent``).
        self.late_commands_in_trace = 0

    def _complete_tick(self, k: int, have_feedback: bool) -> bool:
        fresh = super()._complete_tick(k, have_feedback)
        sched = self.replay_scheduler
        rec = sched.timeline.after(k)
        if fresh and rec is not None and rec.lo + sched.offset > sched.deadline(k + 1):
            self.late_commands_in_trace += 1
        return fresh

    def _prepare(self) -> None:
        """Nothing: a replay is not a real-time run (no SCHED_FIFO, the garbage collector untouched)."""

    def _release(self) -> None:
        self.result.loop = self.statistics()
