"""The replay bus: a python-can bus that *is* the recorded trace.

The real controller loop (:class:`firmware_py.loop.LockstepLoop`) runs on it unchanged. The bus
splits the trace into the frames the controller sent (DBC sender ``CONTROLLER``: the *expected*
frames) and everything else (the rig's frames, foreign ids, error frames: the *inputs*), and
counts ticks by the SYNC frames.

- :meth:`ReplayBus.recv` hands the loop the inputs in recorded order, each one only once every
  controller frame recorded before it has been produced (causality: a status frame that answered
  a controlword is not delivered before that controlword).
- :meth:`ReplayBus.send` compares every frame the loop sends, byte for byte, with the next
  expected frame of the same tick; the SYNC frames re-align the two streams, so one extra or
  missing frame does not shift the comparison of every later tick.
- When the loop waits for an input the trace does not offer yet, the bus advances the loop's
  :class:`VirtualClock` instead of letting wall time pass: the loop's own watchdog then decides,
  as it did when the trace was recorded (e.g. a run whose rig stopped answering replays its
  watchdog fault and shut-down frame for frame).
- When every recorded frame has been used and the controller still waits or sends, the trace has
  ended. Of a trace known to be complete (its run's ``metrics.json`` says how many frames it
  holds) that is a divergence like any other; of a trace of unknown extent (``candump`` stopped
  early) the replay stops there, and what the controller does after the end is not compared.

Only the order of frames matters, never their timestamps.
"""

from __future__ import annotations

import copy
from collections import Counter
from dataclasses import dataclass

import can

from tools.replay.frames import in_dbc, is_controller_frame, same_frame, sync_id
from tools.replay.reader import TraceFrame

__all__ = ["VirtualClock", "Divergence", "ReplayStopped", "TraceEnded", "ReplayBus"]

#: Prefix of the replay's own stop messages (so they are not mistaken for controller faults).
STOP_TAG = "replay: "


class VirtualClock:
    """The loop's watchdog clock during replay (s): still unless the loop starves."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def advance(self, dt_s: float) -> None:
        """Let *dt_s* seconds pass."""
        self.now += dt_s


class ReplayStopped(can.CanOperationError):
    """Raised into the loop to end the replay (first divergence found, or the trace has ended)."""


class TraceEnded(ReplayStopped):
    """The loop waits for input and the trace holds nothing more."""


@dataclass
class Divergence:
    """One place where the replayed controller differs from the recorded one.

    :ivar kind: ``changed`` (same place, other bytes), ``missing`` (recorded, not produced in that
        tick), ``extra`` (produced, not recorded in that tick), ``unproduced`` (recorded frames left
        when the controller stopped; *count* of them, *expected* the first).
    :ivar tick: the controller's tick when it was found (``-1``: before the first SYNC).
    :ivar expected: the recorded frame (``None`` for ``extra``).
    :ivar expected_tick: the tick the recorded frame belongs to.
    :ivar produced: the frame the controller sent (``None`` for ``missing``/``unproduced``).
    """

    kind: str
    tick: int
    expected: TraceFrame | None
    expected_tick: int | None
    produced: can.Message | None
    count: int = 1


class ReplayBus(can.BusABC):
    """A bus that plays *frames* to the controller and checks what it sends.

    :param frames: the trace, in recorded order.
    :param clock: the loop's watchdog clock (advanced when the loop starves).
    :param stop_at_first: end the replay at the first divergence (else record every one).
    :param interrupted_at: index (into *frames*) of the first frame of the recorded shut-down of a
        run that was interrupted by Ctrl-C, if known: the replay interrupts the controller at the
        same point instead of reporting the interruption as a divergence.
    :param complete: the trace is known to hold the whole run (frames the controller sends after
        its end are divergences); else the replay stops where the trace ends.
    """

    def __init__(self, frames: list[TraceFrame], *, clock: VirtualClock, stop_at_first: bool = True,
                 interrupted_at: int | None = None, complete: bool = False) -> None:
        super().__init__(channel="replay")
        self.channel_info = "canrig replay"
        self.frames = frames
        self.clock = clock
        self.stop_at_first = stop_at_first
        self.interrupted_at = interrupted_at
        self.complete = complete
        sid = sync_id()
        self._expected: list[int] = []
        self._inputs: list[int] = []
        self._tick_of: list[int] = []
        tick = -1
        for i, f in enumerate(frames):
            ctrl = is_controller_frame(f.msg)
            if ctrl and f.msg.arbitration_id == sid:
                tick += 1
            self._tick_of.append(tick)
            (self._expected if ctrl else self._inputs).append(i)
        #: SYNC frames in the trace.
        self.trace_ticks = tick + 1
        self._sid = sid
        self._e = 0
        self._r = 0
        #: The controller's tick: SYNCs it sent, minus one.
        self.tick = -1
        self.divergences: list[Divergence] = []
        self.frames_compared = 0
        self.frames_identical = 0
        self.ticks_compared = 0
        self.inputs_fed = 0
        self.unknown_ids: Counter[str] = Counter()
        self.starved_polls = 0
        self.stopped = False
        self.ended_at_tick: int | None = None
        self.interrupt_emulated = False
        self.sent_after_stop = 0

    # -- what the trace holds ---------------------------------------------------------------
    @property
    def expected_total(self) -> int:
        """Controller frames in the trace."""
        return len(self._expected)

    @property
    def inputs_total(self) -> int:
        """Frames in the trace that are not the controller's."""
        return len(self._inputs)

    def tick_of(self, index: int) -> int:
        """The tick (SYNC segment) frame *index* belongs to (-1 before the first SYNC)."""
        return self._tick_of[index]

    def pending_expected(self) -> list[int]:
        """Indices of the recorded controller frames not compared yet."""
        return self._expected[self._e:]

    def pending_inputs(self) -> int:
        """Inputs not delivered."""
        return len(self._inputs) - self._r

    # -- python-can bus interface -----------------------------------------------------------
    def _frontier(self) -> int:
        return self._expected[self._e] if self._e < len(self._expected) else len(self.frames)

    def _emulate_interrupt(self) -> None:
        self.interrupted_at = None
        self.interrupt_emulated = True
        raise KeyboardInterrupt

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next recorded input if the controller has produced everything recorded before it;
        else ``None`` after advancing the virtual clock by *timeout*."""
        if self.stopped:
            raise ReplayStopped(STOP_TAG + "stopped")
        if self._r < len(self._inputs) and self._inputs[self._r] < self._frontier():
            frame = self.frames[self._inputs[self._r]]
            self._r += 1
            self.inputs_fed += 1
            if not in_dbc(frame.msg) and not frame.msg.is_error_frame:
                self.unknown_ids[f"0x{frame.msg.arbitration_id:03X}"] += 1
            return copy.copy(frame.msg)
        # a wait (not the zero-timeout drain the loop does before each send) at the recorded
        # interruption point: the recorded run took its Ctrl-C here
        if self.interrupted_at is not None and self._frontier() == self.interrupted_at and timeout != 0.0:
            self._emulate_interrupt()
        if self._exhausted() and not self.complete:
            self._end()
        self.starved_polls += 1
        self.clock.advance(max(timeout or 0.0, 1e-3))
        return None

    def _exhausted(self) -> bool:
        return self._r >= len(self._inputs) and self._e >= len(self._expected)

    def _end(self) -> None:
        self.stopped = True
        self.ended_at_tick = self.tick
        raise TraceEnded(STOP_TAG + f"the trace ends during tick {self.tick}")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.recv(timeout), True

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Compare *msg* with the recorded controller frame at this point of the tick."""
        if self.stopped:
            self.sent_after_stop += 1
            raise ReplayStopped(STOP_TAG + "stopped")
        exp, tick_of = self._expected, self._tick_of
        if (self.interrupted_at is not None and self._frontier() == self.interrupted_at
                and not same_frame(self.frames[self.interrupted_at].msg, msg)):
            self._emulate_interrupt()
        if self._exhausted() and not self.complete:
            self.sent_after_stop += 1
            self._end()
        is_sync = msg.arbitration_id == self._sid and not msg.is_extended_id
        if is_sync:
            new_tick = self.tick + 1
            while self._e < len(exp) and tick_of[exp[self._e]] < new_tick:
                i = exp[self._e]
                self._e += 1
                self._diverge(Divergence("missing", self.tick, self.frames[i], tick_of[i], None))
            self.tick = new_tick
        if self._e < len(exp) and tick_of[exp[self._e]] == self.tick:
            i = exp[self._e]
            self._e += 1
            self.frames_compared += 1
            if same_frame(self.frames[i].msg, msg):
                self.frames_identical += 1
                self.ticks_compared += is_sync
            else:
                self._diverge(Divergence("changed", self.tick, self.frames[i], tick_of[i], copy.copy(msg)))
        else:
            self._diverge(Divergence("extra", self.tick, None, None, copy.copy(msg)))

    def _diverge(self, d: Divergence) -> None:
        self.divergences.append(d)
        if self.stop_at_first:
            self.stopped = True
            raise ReplayStopped(STOP_TAG + f"{d.kind} frame at tick {d.tick}")

    def finish(self) -> None:
        """After the loop returned: recorded controller frames it never produced."""
        rest = self.pending_expected()
        if rest and not self.stopped:
            i = rest[0]
            self.divergences.append(Divergence("unproduced", self.tick, self.frames[i], self._tick_of[i], None,
                                               count=len(rest)))
