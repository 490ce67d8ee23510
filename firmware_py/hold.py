"""The hold policy and who stalled (pure: the loop measures, this decides).

:class:`HoldPolicy`: without valid feedback a tick holds the last command, for at most
``[controller] hold_ticks`` consecutive ticks; one more and the run faults ``feedback_lost``.

:class:`StallWatch`: the real-time loop's own clock, read when each SYNC goes out. Between two
SYNCs of a controller that runs, at most 2 periods pass (it waits for feedback until the latest
start of the next tick, holds, and resumes at the deadline after); a longer gap means the
controller's own process did not run (the host stalled it, or it was stopped). When a run faults
and such a gap lies just before the fault, the fault that followed (the drive's SYNC-loss EMCY,
its statusword in FAULT, ``feedback_lost``) is a consequence of the controller's stall:
:meth:`StallWatch.judge` returns a ``controller_stalled`` fault that says how long, to be reported
first. When the controller was on time, a ``feedback_lost`` names the round trips of the last
fresh ticks (:meth:`StallWatch.roundtrips_text`).
"""

from __future__ import annotations

from collections import deque

from canrig.runtime.faults import Fault, FaultReason

__all__ = ["HoldPolicy", "StallWatch", "stall_allowance_periods"]

#: SYNC gaps :class:`StallWatch` keeps (the drives' SYNC-loss watchdog looks back no further than
#: this many periods, by default 9).
GAPS_KEPT = 16
#: Round trips of fresh ticks :class:`StallWatch` keeps for a ``feedback_lost`` fault's detail.
ROUNDTRIPS_KEPT = 5


def stall_allowance_periods(hold_ticks: int) -> int:
    """The longest gap between two SYNCs (periods) a running controller may leave: ``hold_ticks + 1``
    (the time after which it would fault on missing feedback itself), and at least 3 (a held tick
    waits for its feedback until half a period past the next deadline, then the skip policy resumes
    at the deadline after: 2 periods between SYNCs with the controller on time)."""
    return max(hold_ticks + 1, 3)


#: Faults a controller's own stall causes: the drive's SYNC-loss / heartbeat / command-timeout EMCY, its
#: statusword in FAULT, feedback that the stopped controller could not take in time.
CONSEQUENCES = (FaultReason.FEEDBACK_LOST, FaultReason.EMCY, FaultReason.DRIVE_FAULT)


class HoldPolicy:
    """Consecutive ticks without a fresh command.

    :param hold_ticks: how many consecutive ticks may hold the last command.
    """

    def __init__(self, hold_ticks: int) -> None:
        self.hold_ticks = hold_ticks
        #: consecutive ticks held so far
        self.held = 0

    def fresh(self) -> None:
        """A fresh command went out."""
        self.held = 0

    def hold(self) -> bool:
        """One more tick without a fresh command.

        :returns: whether that is one more than the policy allows (the run must fault).
        """
        self.held += 1
        return self.held > self.hold_ticks

    def lost_detail(self, reason: str) -> str:
        """The ``feedback_lost`` detail for feedback *reason* (``missing`` or a rejection)."""
        what = "no feedback" if reason == "missing" else f"feedback rejected ({reason})"
        return f"{what} for {self.held} consecutive ticks (the last command is held for at most {self.hold_ticks})"


class StallWatch:
    """Gaps between the controller's SYNCs on its own clock, and round trips of its fresh ticks.

    :param period_s: the control period (s).
    :param allowance_s: the longest gap (s) a controller that runs can leave between two SYNCs
        (the loop passes :func:`stall_allowance_periods` periods).
    """

    def __init__(self, period_s: float, allowance_s: float) -> None:
        self.period_s = period_s
        self.allowance_s = allowance_s
        self.last_sync_s: float | None = None
        self.last_sync_tick: int | None = None
        #: the largest gap between two consecutive SYNCs (s) and the tick of the later one
        self.largest_gap_s = 0.0
        self.largest_gap_tick: int | None = None
        #: gaps longer than the allowance, over the whole run
        self.stalls = 0
        self._gaps: deque[tuple[float, int]] = deque(maxlen=GAPS_KEPT)
        self._roundtrips: deque[float] = deque(maxlen=ROUNDTRIPS_KEPT)

    def on_sync(self, k: int, t_s: float) -> None:
        """SYNC *k* goes out at *t_s* (the loop's clock)."""
        last = self.last_sync_s
        if last is not None:
            gap = t_s - last
            self._gaps.append((gap, k))
            if gap > self.largest_gap_s:
                self.largest_gap_s, self.largest_gap_tick = gap, k
            if gap > self.allowance_s:
                self.stalls += 1
        self.last_sync_s, self.last_sync_tick = t_s, k

    def on_fresh(self, roundtrip_s: float) -> None:
        """A tick got its feedback *roundtrip_s* after its SYNC."""
        self._roundtrips.append(roundtrip_s)

    def judge(self, now_s: float, first: Fault | None) -> Fault | None:
        """The ``controller_stalled`` fault to report before *first* (the fault the run ended on),
        or ``None`` when the controller was on time.

        :param now_s: when the fault was detected (the loop's clock).
        """
        if first is None or first.reason not in CONSEQUENCES:
            return None
        gap, at = max(self._gaps, default=(0.0, None))
        if self.last_sync_s is not None and now_s - self.last_sync_s > gap:
            gap, at = now_s - self.last_sync_s, None
        if gap <= self.allowance_s:
            return None
        if at is None:
            where = f"after the SYNC of tick {self.last_sync_tick} it sent nothing for {1e3 * gap:.1f} ms"
        else:
            where = f"the SYNC of tick {at} went out {1e3 * gap:.1f} ms after the one before"
        return Fault(
            FaultReason.CONTROLLER_STALLED,
            tick=first.tick,
            detail=f"the controller's own loop did not run: {where} ({gap / self.period_s:.0f} periods; a running "
            f"controller leaves at most {1e3 * self.allowance_s:.1f} ms): the host stalled it; the {first.reason} "
            "that followed is a consequence",
        )

    def roundtrips_text(self) -> str:
        """The round trips of the last fresh ticks, for a ``feedback_lost`` fault's detail."""
        if not self._roundtrips:
            return "no tick had its feedback before"
        rts = ", ".join(f"{1e3 * r:.2f}" for r in self._roundtrips)
        return f"the controller was on time; round trips of the last {len(self._roundtrips)} fresh ticks: {rts} ms"
