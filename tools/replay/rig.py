"""``replay_rig``: the rig alone, driven by the recorded controller frames (``canrig replay --rig``).

:func:`canrig.tools.replay.engine.replay_trace` checks the controller against a trace; this module
checks the *plant's side*. The real :class:`~canrig.rig_sim.node.RigNode` is rebuilt from the
trace's configuration (:func:`canrig.tools.run.config.resolve`, as ``canrig run`` builds it) and fed,
in recorded order, every frame of the trace that the rig did not send itself (the controller's
NMT, SYNC, controlwords, torque commands and heartbeats; foreign frames too, which it ignores).
Every frame it answers with is compared, byte for byte, with the next frame the rig sent in the
trace. Lockstep and deterministic: the node never reads a clock (its time is the SYNC count), so
the replay needs neither a bus nor wall time.

Why the stream comparison is exact for any trace recorded on an order-keeping bus (virtual,
python-can-remote, SocketCAN): the rig answers each frame as it arrives, and one sender's frames
reach every receiver in the order sent. What the rig sent is therefore a function of the
controller's frames alone, and the recorded rig frames are that function's output in order,
whatever the transport, rate or real-time misses (a skipped tick is a jump of the SYNC counter,
which the rig integrates as the periods that passed).

Fault injection of the run (``run.faults``) is replayed with the same seeded injectors the run
used: the controller's frames pass through its ``ctrl`` injector on their way to the rig, the rig's
answers through its ``rig`` injector on their way to the comparison.

A drive serving a real-time bus beats on its own clock (CiA 301 heartbeat producer, wall time):
in a real-time trace, and before the first SYNC of any trace (a standalone rig beats on wall time
until its master says it runs in lockstep), those heartbeats are no function of the controller's
frames, so they are left out of the comparison (a note says how many); its boot-up messages are
compared.

What it cannot replay: the rig's SYNC-loss watchdog (wall time without SYNC; its EMCY 0x8100 is
reported as recorded, not produced, with a note), and a rig that did not start fresh (a standalone
rig that served other controllers before the trace began: its plant state is not the initial one).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import can

from canrig.dbc.canopen import EmcyCode
from canrig.dbc.codec import get_codec
from canrig.dbc.errors import FrameError
from canrig.rig_sim.node import RigNode
from canrig.runtime.faultbus import FaultyBus, parse_fault
from canrig.runtime.seeds import run_seeds
from canrig.tools.replay.engine import find_config
from canrig.tools.replay.frames import (
    decode_signals,
    in_dbc,
    is_controller_frame,
    same_frame,
    sync_id,
)
from canrig.tools.replay.rigreport import RigDivergence, RigReplayReport, format_rig_report, rig_report_json
from canrig.tools.run.config import resolve
from canrig.tools.trace.reader import TraceFrame, read_trace

__all__ = ["RigDivergence", "RigReplayReport", "format_rig_report", "is_rig_frame", "replay_rig", "rig_report_json"]


def is_rig_frame(msg: can.Message) -> bool:
    """A standard data frame of a DBC message the drives send (any sender but the controller)."""
    return in_dbc(msg) and not msg.is_remote_frame and not is_controller_frame(msg)


class _Capture(can.BusABC):
    """The end of a fault injector: collects what it lets through, in order."""

    def __init__(self) -> None:
        super().__init__(channel="rig-replay")
        self.out: list[can.Message] = []

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.out.append(msg)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return None, False


def _timer_heartbeat(msg: can.Message) -> bool:
    """A drive's heartbeat other than its boot-up message."""
    return is_rig_frame(msg) and 0x701 <= msg.arbitration_id <= 0x77F and len(msg.data) == 1 and msg.data[0] & 0x7F != 0


def _is_sync_loss(msg: can.Message) -> bool:
    """An EMCY frame with error code 0x8100 (SYNC timeout)."""
    mc = get_codec().by_id.get(msg.arbitration_id)
    if mc is None or not mc.name.startswith("EMCY_"):
        return False
    try:
        values = dict(zip(mc.signals, mc.decode(bytes(msg.data))))
    except (FrameError, ValueError):
        return False
    return values.get("error_code") == EmcyCode.sync_timeout


def _differing_signals(recorded: can.Message, produced: can.Message) -> list[tuple[str, Any, Any]]:
    a, b = decode_signals(recorded), decode_signals(produced)
    if isinstance(a, str) or isinstance(b, str):
        return [] if a == b else [("(frame)", a, b)]
    diff = [(name, a.get(name), b.get(name)) for name in dict.fromkeys([*a, *b]) if a.get(name) != b.get(name)]
    # the CRC follows the other signals: name it only when nothing else differs (a corrupted frame)
    return [d for d in diff if d[0] != "crc"] or diff


class _Comparator:
    """Compares the rig's answers with the recorded rig frames, tick by tick (SYNCs re-align)."""

    def __init__(self, recorded: list[tuple[TraceFrame, int]], stop_at_first: bool) -> None:
        self.recorded = recorded
        self.stop_at_first = stop_at_first
        self.r = 0
        self.divergences: list[RigDivergence] = []
        self.compared = 0
        self.identical = 0
        self.stopped = False
        #: Frames the rig produced after the recording ended (see :meth:`produced`).
        self.past_end = 0

    def _diverge(self, d: RigDivergence) -> None:
        self.divergences.append(d)
        if self.stop_at_first:
            self.stopped = True

    def new_tick(self, tick: int) -> None:
        """The rig is about to answer SYNC *tick*: recorded frames of earlier ticks are missing."""
        while not self.stopped and self.r < len(self.recorded) and self.recorded[self.r][1] < tick:
            frame, t = self.recorded[self.r]
            self.r += 1
            self._diverge(RigDivergence("missing", t, frame, None))

    def produced(self, msg: can.Message, tick: int, answers_tail: bool = False) -> None:
        """The rig sent *msg* during *tick*.

        :param answers_tail: *msg* answers a controller frame of the trace's tail (after the last
            recorded rig frame, no SYNC among them). Once every recorded rig frame has been
            matched, such a frame came after the recording stopped: counted in :attr:`past_end`,
            not compared, since the trace holds nothing to compare it with.
        """
        if self.stopped:
            return
        if answers_tail and self.r >= len(self.recorded):
            self.past_end += 1
            return
        if self.r < len(self.recorded):
            frame, t = self.recorded[self.r]
            # a recorded frame numbered with a later tick than the rig's answer arrived late at the
            # recorder: the controller had sent later SYNCs by then (real time, a held tick), which
            # does not change what the rig sent, nor in which order; so it matches if it is the same
            same = same_frame(frame.msg, msg)
            if t <= tick or same:
                self.r += 1
                self.compared += 1
                if same:
                    self.identical += 1
                else:
                    self._diverge(RigDivergence("changed", t, frame, msg, _differing_signals(frame.msg, msg)))
                return
        self._diverge(RigDivergence("extra", tick, None, msg))

    def finish(self) -> None:
        rest = len(self.recorded) - self.r
        if rest and not self.stopped:
            frame, t = self.recorded[self.r]
            self.divergences.append(RigDivergence("missing", t, frame, None, count=rest))


def replay_rig(
    trace: str | Path, config: str | Path | None = None, *, all_divergences: bool = False
) -> RigReplayReport:
    """Drive the rig configured by *config* (default: ``config.toml`` beside *trace*) with the
    recorded controller frames of *trace* and compare its answers with the recorded rig frames.

    :param all_divergences: record every divergence instead of stopping at the first.
    :raises canrig.tools.trace.reader.TraceError: the trace cannot be read (file, line, what).
    :raises canrig.tools.replay.engine.ReplaySetupError: no configuration found.
    :raises canrig.runtime.configfile.ConfigError: the configuration is invalid.
    """
    trace = Path(trace)
    frames = read_trace(trace)
    cfg = find_config(trace, Path(config) if config is not None else None)
    resolved = resolve(cfg)
    setup = resolved.rig
    notes: list[str] = []
    wall_beats = resolved.run.mode == "realtime"
    # the drive's own heartbeat timer on wall time (a real-time bus, or a standalone rig before its
    # master said it runs in lockstep, which no SYNC precedes): not the controller's doing
    first_sync = next((i for i, f in enumerate(frames) if f.msg.arbitration_id == sync_id()), len(frames))
    kept = [f for i, f in enumerate(frames) if not (_timer_heartbeat(f.msg) and (wall_beats or i < first_sync))]
    timer_beats = len(frames) - len(kept)
    if timer_beats:
        when = "real time" if wall_beats else "before the first SYNC"
        notes.append(f"{timer_beats} drive heartbeat(s) from its own wall-clock timer ({when}): not compared")
    frames = kept
    sid = sync_id()
    # tick of every frame: SYNCs sent by the controller before it, minus one
    recorded: list[tuple[TraceFrame, int]] = []
    inputs: list[tuple[TraceFrame, int]] = []
    tick = -1
    for f in frames:
        if is_controller_frame(f.msg) and f.msg.arbitration_id == sid:
            tick += 1
        (recorded if is_rig_frame(f.msg) else inputs).append((f, tick))
    ticks_in_trace = tick + 1
    # The trace's tail: the controller frames after the last recorded rig frame, or the last one.
    # Without a SYNC among them (no tick the controller waited on), what the rig answered to them
    # after every recorded rig frame came after the controller stopped receiving (its shut-down,
    # or the abort of a refused bring-up): not in the recording, so not compared.
    last_rig = max((i for i, f in enumerate(frames) if is_rig_frame(f.msg)), default=-1)
    tail_from = min(sum(1 for f in frames[: last_rig + 1] if not is_rig_frame(f.msg)), max(0, len(inputs) - 1))
    tail_has_sync = any(f.msg.arbitration_id == sid and is_controller_frame(f.msg) for f, _t in inputs[tail_from:])
    cmp = _Comparator(recorded, stop_at_first=not all_divergences)

    node = RigNode(setup)
    if wall_beats:
        node.use_wall_clock()  # its heartbeats follow a clock the replay does not have: none produced
    period = setup.period_s
    faults = [parse_fault(s) for s in resolved.run.faults]
    rig_out = _Capture()
    rig_tx: can.BusABC = rig_out
    seeds = run_seeds(resolved.run.seed)  # the seeds of canrig run's injectors
    if any(f.side == "rig" for f in faults):
        rig_tx = FaultyBus(rig_out, [f for f in faults if f.side == "rig"], seed=seeds.rig_faults, period_s=period)
    ctrl_out = _Capture()
    ctrl_tx: can.BusABC = ctrl_out
    if any(f.side == "ctrl" for f in faults):
        ctrl_tx = FaultyBus(ctrl_out, [f for f in faults if f.side == "ctrl"], seed=seeds.ctrl_faults, period_s=period)

    state = {"tick": -1}
    in_tail = [False]  # the input being answered is in the trace's tail (set per input below)

    def answer(replies: list[can.Message]) -> None:
        for msg in replies:
            rig_tx.send(msg)
        for msg in rig_out.out:
            cmp.produced(msg, state["tick"], in_tail[0])
        rig_out.out.clear()

    # A rig canrig started announces itself before the controller's first frame; a rig that booted
    # before the trace began (a standalone rig, `--rig none`) answers the controller's NMT reset.
    boot = node.boot()
    if frames and is_rig_frame(frames[0].msg):
        answer(boot)
    else:
        notes.append("the trace begins with the controller's frames: the rig booted before it (not compared)")
    fed = 0
    try:
        for i, (f, _t) in enumerate(inputs):
            if cmp.stopped:
                break
            in_tail[0] = i >= tail_from and not tail_has_sync
            ctrl_tx.send(f.msg)
            for msg in ctrl_out.out:
                if msg.arbitration_id == sid and not msg.is_extended_id and is_controller_frame(msg):
                    state["tick"] += 1
                    cmp.new_tick(state["tick"])
                fed += 1
                answer(node.handle(msg))
            ctrl_out.out.clear()
    finally:  # frames an injector still holds were never delivered in the recorded run either
        for bus in (rig_tx, ctrl_tx, rig_out, ctrl_out):  # (shutting down twice is harmless)
            if isinstance(bus, FaultyBus):
                bus.discard_held()
            bus.shutdown()
    cmp.finish()
    if cmp.past_end:
        notes.append(
            f"{cmp.past_end} rig frame(s) answering the controller's last frames (no SYNC among them) came "
            "after the recording ended (the controller had stopped receiving): not compared"
        )
    if any(d.kind == "missing" and d.expected is not None and _is_sync_loss(d.expected.msg) for d in cmp.divergences):
        notes.append(
            "the recorded rig sent EMCY sync_timeout: its SYNC-loss watchdog runs on wall time, which a "
            "replay does not have, so that frame cannot be produced"
        )
    done = cmp.divergences[0].tick if cmp.divergences else state["tick"] + 1
    ticks_compared = max(0, min(done, ticks_in_trace))
    return RigReplayReport(
        trace=trace,
        config=cfg,
        plant=resolved.run.plant,
        law=resolved.run.law,
        rate_hz=resolved.run.rate_hz,
        frames_in_trace=len(frames) + timer_beats,
        ticks_in_trace=ticks_in_trace,
        rig_frames_in_trace=len(recorded) + timer_beats,
        rig_frames_not_compared=timer_beats,
        inputs_in_trace=len(inputs),
        ticks_compared=ticks_compared,
        frames_compared=cmp.compared,
        frames_identical=cmp.identical,
        inputs_fed=fed,
        divergences=cmp.divergences,
        notes=notes,
        all_divergences=all_divergences,
    )
