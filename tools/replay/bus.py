"""The replay bus: a python-can bus that *is* the recorded trace.

The real controller loop runs on it unchanged. The bus holds the attributed trace
(:class:`~canrig.tools.replay.view.TraceView`): the frames the controller sent (the *expected*
frames) and those it received (the *inputs*); ids the DBC does not know and other channels were
left out when the trace was attributed.

- :meth:`ReplayBus.recv` hands the loop the inputs in recorded order, each one only once every
  controller frame recorded before it has been produced (causality: a status frame that answered
  a controlword is not delivered before that controlword).
- :meth:`ReplayBus.send` compares every frame the loop sends, byte for byte, with the next
  expected frame of the same SYNC segment; the SYNC frames re-align the two streams, so one extra
  or missing frame does not shift the comparison of every later tick. A difference is in
  **timing** (another message, another tick's SYNC counter, a frame missing or extra: the
  controller did something at another time) or in **values** (the same message for the same tick
  with other signal values).
- When the loop waits for an input the trace does not offer yet, the bus advances the loop's
  :class:`~canrig.tools.replay.clock.VirtualClock` by the wait instead of letting wall time pass:
  the loop's own watchdogs and deadlines then decide, as they did on the bus.
- A recorded run that was interrupted (Ctrl-C) is interrupted at the same point: where the
  recorded shut-down begins, when the controller would do anything else there.
- When every recorded frame has been used and the controller still waits or sends, the trace has
  ended. Of a trace known to be complete (its ``metrics.json`` counts its frames) that is a
  divergence like any other; of a trace of unknown extent the replay stops there, and what the
  controller does after the end is not compared.

The engine puts a listener's log back into bus order first (:mod:`~canrig.tools.replay.order`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import can

from canrig.dbc.codec import get_codec
from canrig.runtime.errors import CanrigError
from canrig.tools.replay.clock import VirtualClock
from canrig.tools.replay.frames import same_frame, sync_id
from canrig.tools.replay.view import TraceView
from canrig.tools.trace.reader import TraceFrame

__all__ = ["Divergence", "ReplayBus", "ReplayStopped", "TraceEnded", "classify"]

#: Prefix of the replay's own stop messages (so they are not mistaken for controller faults).
STOP_TAG = "replay: "


class ReplayStopped(CanrigError, can.CanOperationError):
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
    :ivar aspect: ``timing`` or ``values`` (:func:`classify`).
    """

    kind: str
    tick: int
    expected: TraceFrame | None
    expected_tick: int | None
    produced: can.Message | None
    count: int = 1
    aspect: str = "timing"


def classify(expected: can.Message, produced: can.Message, codec: Any = None) -> str:
    """``values`` when *produced* is the same message as *expected*, for the same tick (same SYNC
    counter, if it carries one), with other signal values; else ``timing``. *codec*: the run's bus
    profile's (default: the canonical DBC's)."""
    if expected.arbitration_id != produced.arbitration_id or expected.is_extended_id != produced.is_extended_id:
        return "timing"
    mc = (codec or get_codec()).by_id.get(expected.arbitration_id)
    if mc is None or len(expected.data) != mc.length or len(produced.data) != mc.length:
        return "values"
    name = "counter" if mc.name == "SYNC" else "sync_counter"
    if name in mc.signals:
        try:
            a = mc.decode(bytes(expected.data))[mc.signals.index(name)]
            b = mc.decode(bytes(produced.data))[mc.signals.index(name)]
        except ValueError:
            return "values"
        if a != b:
            return "timing"
    return "values"


class ReplayBus(can.BusABC):
    """A bus that plays the trace *view* to the controller and checks what it sends.

    :param view: the attributed trace.
    :param clock: the loop's clock (advanced when the loop waits for what the trace does not offer).
    :param stop_at_first: end the replay at the first divergence (else record every one).
    :param complete: the trace is known to hold the whole run (frames the controller sends after
        its end are divergences); else the replay stops where the trace ends.
    :param interrupt: the recorded run may have been interrupted by Ctrl-C: interrupt the
        controller at the recorded shut-down (``view.ending.shutdown_at``), or where the trace ends
        when it has none, if the controller would otherwise go on.
    """

    def __init__(
        self,
        view: TraceView,
        *,
        clock: VirtualClock,
        stop_at_first: bool = True,
        complete: bool = False,
        interrupt: bool = False,
    ) -> None:
        super().__init__(channel="replay")
        self.channel_info = "canrig replay"
        self.view = view
        self.frames = view.frames
        self.clock = clock
        self.stop_at_first = stop_at_first
        self.complete = complete
        self.interrupt_pending = interrupt
        self.interrupt_at = view.ending.shutdown_at if interrupt else None
        self._expected = view.controller_indices()
        self._inputs = view.input_indices()
        #: Per frame: its SYNC segment (0 for the first SYNC and what follows it, -1 before).
        self._segment: list[int] = []
        seg = -1
        syncs = {t.sync for t in view.ticks}
        for i in range(len(self.frames)):
            seg += i in syncs
            self._segment.append(seg)
        self._tick_numbers = [t.k for t in view.ticks]
        #: SYNC frames in the trace.
        self.trace_syncs = len(view.ticks)
        self._sid = sync_id()
        self._e = 0
        self._r = 0
        #: The controller's SYNC segment (SYNCs it sent, minus one).
        self.segment = -1
        self.divergences: list[Divergence] = []
        self.frames_compared = 0
        self.frames_identical = 0
        self.ticks_compared = 0
        self.inputs_fed = 0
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
        """Frames in the trace fed to the controller."""
        return len(self._inputs)

    def tick_of_segment(self, seg: int) -> int:
        """The recorded tick number of SYNC segment *seg* (-1 before the first SYNC; past the
        trace's last SYNC, counted on from it)."""
        if seg < 0:
            return -1
        nums = self._tick_numbers
        return nums[seg] if seg < len(nums) else (nums[-1] if nums else -1) + seg - len(nums) + 1

    def tick_of(self, index: int) -> int:
        """The recorded tick frame *index* belongs to (-1 before the first SYNC)."""
        return self.tick_of_segment(self._segment[index])

    @property
    def tick(self) -> int:
        """The controller's tick (the recorded number of its SYNC segment)."""
        return self.tick_of_segment(self.segment)

    def pending_expected(self) -> list[int]:
        """Indices of the recorded controller frames not compared yet."""
        return self._expected[self._e :]

    def pending_inputs(self) -> int:
        """Inputs not delivered."""
        return len(self._inputs) - self._r

    # -- python-can bus interface -----------------------------------------------------------
    def _frontier(self) -> int:
        return self._expected[self._e] if self._e < len(self._expected) else len(self.frames)

    def _maybe_interrupt(self, waiting: bool, msg: can.Message | None = None) -> None:
        """Emulate the recorded Ctrl-C if the controller is where the recorded run took it."""
        if not self.interrupt_pending:
            return
        at_end = self._e >= len(self._expected) and self._r >= len(self._inputs)
        here = at_end and (waiting or msg is not None)
        if self.interrupt_at is not None and self._frontier() == self.interrupt_at:
            here = waiting or (msg is not None and not same_frame(self.frames[self.interrupt_at].msg, msg))
        if here:
            self.interrupt_pending = False
            self.interrupt_emulated = True
            raise KeyboardInterrupt

    def at(self, index: int | None) -> bool:
        """The controller has produced every recorded frame before *index*, and not that one."""
        return index is not None and self._frontier() == index

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next recorded input if the controller has produced everything recorded before it;
        else ``None`` after advancing the virtual clock by *timeout*."""
        if self.stopped:
            raise ReplayStopped(STOP_TAG + "stopped")
        if self._r < len(self._inputs) and self._inputs[self._r] < self._frontier():
            frame = self.frames[self._inputs[self._r]]
            self._r += 1
            self.inputs_fed += 1
            return copy.copy(frame.msg)
        waiting = bool(timeout)  # not the zero-timeout drain the loop does before each send
        if waiting:
            self._maybe_interrupt(True)
        if self._exhausted() and not self.complete:
            self._end()
        if waiting:
            self.starved_polls += 1
            self.clock.advance(timeout or 0.0)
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
        self._maybe_interrupt(False, msg)
        if self._exhausted() and not self.complete:
            self.sent_after_stop += 1
            self._end()
        exp, seg_of = self._expected, self._segment
        is_sync = msg.arbitration_id == self._sid and not msg.is_extended_id
        if is_sync:
            new = self.segment + 1
            while self._e < len(exp) and seg_of[exp[self._e]] < new:
                i = exp[self._e]
                self._e += 1
                self._diverge(Divergence("missing", self.tick, self.frames[i], self.tick_of(i), None))
            self.segment = new
        if self._e < len(exp) and seg_of[exp[self._e]] == self.segment:
            i = exp[self._e]
            self._e += 1
            self.frames_compared += 1
            if same_frame(self.frames[i].msg, msg):
                self.frames_identical += 1
                self.ticks_compared += is_sync
            else:
                aspect = classify(self.frames[i].msg, msg, self.view.codec)
                self._diverge(
                    Divergence("changed", self.tick, self.frames[i], self.tick_of(i), copy.copy(msg), 1, aspect)
                )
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
            self.divergences.append(
                Divergence("unproduced", self.tick, self.frames[i], self.tick_of(i), None, len(rest))
            )
