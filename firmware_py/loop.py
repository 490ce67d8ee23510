"""The controller's thin I/O layer: the fixed-rate loop on a python-can bus.

:class:`ControlLoop` holds what every mode shares: frame dispatch into the supervisor and the
feedback slots, the boot/enable sequence (wait for the nodes' boot-up heartbeats, NMT start, the
CiA 402 enable sequence driven by the statuswords), the shut-down, and a trace sink that sees
every frame the controller sends or receives, in that order.

:class:`LockstepLoop` (:ref:`timing-lockstep`): for tick k it sends SYNC k, waits for that tick's feedback
frame of every node, runs the application and sends the torque commands, which the drives apply
from SYNC k+1; then SYNC k+1 goes out at once. A run is as fast as the machine allows and its
trace (ids and data) is the same on every run and every transport. Real time:
:mod:`canrig.firmware_py.realtime`.

No exception escapes :meth:`ControlLoop.run`: every fault ends the run through the safe stop and
is reported in :class:`LoopResult`.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable

import can

from canrig.dbc.canopen import Controlword, NmtState, PowerState
from canrig.dbc.codec import get_codec
from canrig.dbc.e2e import SYNC_COUNTER_MAX
from canrig.dbc.errors import FrameError
from canrig.dbc.message_codec import Value
from canrig.dbc.profiles import profile_codec
from canrig.firmware_py.apps.base import App
from canrig.firmware_py.bringup import BringupRefused, BringupSettings
from canrig.firmware_py.busio import BusIO
from canrig.firmware_py.config import ControllerParams
from canrig.firmware_py.decode import (
    EMCY_DETAIL,
    EMCY_ERROR_CODE,
    HEARTBEAT_NMT_STATE,
    STATUS_ERROR_CODE,
    STATUS_STATUSWORD,
    FeedbackFrames,
)
from canrig.firmware_py.encode import CommandFrames
from canrig.firmware_py.errors import DriveFault, StartupRefused, WatchdogTimeout
from canrig.firmware_py.faultmap import record_fault
from canrig.firmware_py.hold import HoldPolicy
from canrig.firmware_py.result import FrameSink, LoopResult, RowSink
from canrig.firmware_py.slots import FeedbackSlots
from canrig.firmware_py.startup import StartupSequence
from canrig.firmware_py.stats import Histogram
from canrig.firmware_py.supervisor import Phase, Supervisor
from canrig.runtime.faults import Fault, FaultReason

__all__ = ["BOOT_MODES", "ControlLoop", "FrameSink", "LockstepLoop", "LoopResult"]

#: How the loop learns that the nodes are up: ``wait`` for their boot-up heartbeats (a rig we
#: started), or ``reset`` them with NMT reset-communication first (nodes that booted long ago).
BOOT_MODES = ("wait", "reset")


class ControlLoop(StartupSequence):
    """Shared machinery of the lockstep and real-time loops.

    :param bus: any python-can bus the drives (or the rig) answer on.
    :param app: the controller application.
    :param rate_hz: control rate; tick k has nominal time k / rate_hz.
    :param ticks: number of ticks to run.
    :param params: watchdog and heartbeat settings.
    :param boot: one of :data:`BOOT_MODES`.
    :param sink: sees every frame sent and received (the trace recorder).
    :param idle: called while waiting for frames (an in-process rig services its bus here). It
        returns how many frames it handled, where 0 means the peer is idle and everything it
        sent is already queued (a synchronous transport), or ``None`` when it cannot tell.
    :param clock: monotonic clock for watchdogs and deadlines (injected; seconds).
    :param progress: called as ``progress(k, ticks)`` every ``progress_every`` ticks.
    :param should_abort: polled every ``progress_every`` ticks; a string return ends the run with
        that fault reason (e.g. a child process died).
    :param checkpoint: called at safe points (between ticks, and while waiting with nothing half
        handled); it may raise :class:`KeyboardInterrupt` to stop the run there.
    :param bringup: profile and drive settings of the SDO bring-up (default: profile ``canrig``,
        canrig's virtual drive, the PDOs of the application's plant).
    :param lockstep: tell the drives the master runs in lockstep (default: the loop's kind).
    :param samples: where the per-tick rows go (:attr:`LoopResult.rows`; default a list), e.g. a
        stream to disk so that memory does not grow with the run.
    """

    #: Whether this loop paces SYNCs by computation (told to the drives by the bring-up).
    LOCKSTEP = True

    def __init__(
        self,
        bus: can.BusABC,
        app: App,
        *,
        rate_hz: float,
        ticks: int,
        params: ControllerParams,
        boot: str = "wait",
        sink: FrameSink | None = None,
        idle: Callable[[], object] | None = None,
        clock: Callable[[], float] = time.monotonic,
        progress: Callable[[int, int], None] | None = None,
        progress_every: int = 250,
        should_abort: Callable[[], str | None] | None = None,
        checkpoint: Callable[[], None] | None = None,
        bringup: BringupSettings | None = None,
        lockstep: bool | None = None,
        samples: RowSink | None = None,
    ) -> None:
        if boot not in BOOT_MODES:
            raise ValueError(f"boot = {boot!r}: must be one of {BOOT_MODES}")
        self.bus = bus
        self.io = BusIO(bus)
        self.app = app
        self.period_s = 1.0 / rate_hz
        self.ticks = ticks
        self.params = params
        self.boot = boot
        self.sink = sink
        queue = getattr(sink, "direct_queue", None)
        #: ``record((msg, tx))``: the sink's own list's append, or its ``on_frame``
        self._record: Callable[[tuple[can.Message, bool]], object] | None = None
        self._flush_full: Callable[[], object] | None = None
        self._queue: list[tuple[can.Message, bool]] = queue if queue is not None else []
        self._queue_limit: int = getattr(sink, "batch", 256) if queue is not None else 1 << 62
        if queue is not None:
            self._record, self._flush_full = queue.append, sink.flush_full  # type: ignore[union-attr]
        elif sink is not None:
            on_frame = sink.on_frame
            self._record = lambda entry: on_frame(entry[0], entry[1])
        self.idle = idle
        self.clock = clock
        self.progress = progress
        self.progress_every = max(1, progress_every)
        self.should_abort = should_abort
        self.checkpoint = checkpoint
        self.bringup = bringup or BringupSettings(plant=app.plant)
        self.lockstep = self.LOCKSTEP if lockstep is None else lockstep
        codec = profile_codec(self.bringup.profile)
        self.tx = CommandFrames(app.node_ids, codec, self.bringup.drive.nm_per_permille)
        self.rx = FeedbackFrames(app.node_ids, codec)
        self._sdo = self._sdo_clients()
        self.supervisor = Supervisor(app.node_ids)
        #: The application's compute time per tick (decode to limited command, the law included),
        #: on the perf clock: the law's cost, whatever the loop's own clock is (LoopResult.app_us).
        self.app_time = Histogram()
        self._perf = time.perf_counter
        self.result = LoopResult(columns=app.columns)
        if samples is not None:
            self.result.rows = samples
        self._names = {fid: mc.name for fid, mc in get_codec().by_id.items()}
        #: this tick's feedback (which frame counts for the tick: :mod:`canrig.firmware_py.slots`)
        self.slots = FeedbackSlots(
            app.node_ids, counted=all(mc.signals.count("sync_counter") for mc in self.rx.feedback_codecs())
        )
        self._feedback: dict[int, tuple[Value, ...]] = self.slots.feedback
        self._offer = self.slots.offer
        #: how long the last command is held without fresh feedback (:mod:`canrig.firmware_py.hold`)
        self.hold = HoldPolicy(params.hold_ticks)
        self._booted: set[int] = set()
        #: Start-up steps sent again after a lost frame, by what was awaited (boot, NMT start, enable).
        self.retries: Counter[str] = Counter()
        self._last_counter = 0
        self._tick: int | None = None
        self._last_torques: list[float] = [0.0] * len(app.node_ids)
        self._next_heartbeat = 0  # the tick whose commands carry the next controller heartbeat

    # -- bus primitives ---------------------------------------------------------------------
    def _send(self, *msgs: can.Message, drain: bool = True) -> None:
        """Send *msgs* back to back, after taking in what has already arrived (unless not *drain*):
        the sink then sees every frame in bus order."""
        if drain:
            recv, dispatch = self.io.recv, self._dispatch
            while (pending := recv(0.0)) is not None:
                dispatch(pending)
        send, sent, names, record = self.io.send, self.result.frames_sent, self._names, self._record
        for msg in msgs:
            send(msg)
            sent[names[msg.arbitration_id]] += 1
            if record is not None:
                record((msg, True))

    def _dispatch(self, msg: can.Message) -> None:
        if self._record is not None:
            self._record((msg, False))
        res = self.result
        try:
            rx = self.rx.parse(msg)
        except FrameError as exc:
            res.frames_rejected[exc.reason] += 1
            return
        if rx is None:
            res.frames_ignored += 1
            return
        kind, node, values, name, counter = rx
        res.frames_received[name] += 1
        if kind == "encoders" or kind == "joint_position":
            rejected = self._offer(node, values, counter)
            if rejected is not None:
                res.frames_rejected[rejected] += 1
        elif kind == "status":
            self.supervisor.on_status(node, int(values[STATUS_STATUSWORD]), int(values[STATUS_ERROR_CODE]), self._tick)
        elif kind == "emcy":
            self.supervisor.on_emcy(node, int(values[EMCY_ERROR_CODE]), int(values[EMCY_DETAIL]), self._tick)
        elif kind == "sdo_response":
            self._sdo[node].on_response(msg.arbitration_id, msg.data, msg.timestamp)
        elif kind == "heartbeat" and int(values[HEARTBEAT_NMT_STATE]) == NmtState.boot_up:
            self._booted.add(node)

    def _pump_until(self, done: Callable[[], bool], deadline: float) -> bool:
        """Receive and dispatch frames until *done()* or the clock passes *deadline*."""
        idle, recv, dispatch, clock = self.idle, self.io.recv, self._dispatch, self.clock
        if idle is not None:
            while not done():
                handled = idle()
                got = False
                while (msg := recv(0.0)) is not None:  # everything the peer just sent
                    got = True
                    dispatch(msg)
                    if done():
                        return True
                if not got and (handled == 0 or clock() > deadline):
                    return done()  # the in-process peer is idle (or the watchdog ran out)
            return True
        checkpoint = self.checkpoint
        while not done():
            if checkpoint is not None:  # a safe point: every frame received so far is handled
                checkpoint()
            left = deadline - clock()
            if left <= 0.0:
                return False
            msg = recv(min(0.05, left))
            if msg is not None:
                dispatch(msg)
            elif clock() > deadline:
                return done()
        return True

    def _pump(self, done: Callable[[], bool], what: str, timeout_s: float | None = None) -> None:
        """:meth:`_pump_until` with the watchdog: raise if *done()* is not reached in time."""
        timeout = self.params.response_timeout_s if timeout_s is None else timeout_s
        if not self._pump_until(done, self.clock() + timeout):
            raise WatchdogTimeout(f"no {what} within {timeout:g} s")

    def _begin_tick(self, k: int) -> None:
        counter = k % SYNC_COUNTER_MAX + 1  # sync_counter(k), inline: once per tick
        self._tick = k
        self.slots.begin(k, counter)
        self._send(self.tx.sync(counter))
        self._last_counter = counter

    def _feedback_complete(self) -> bool:
        return self.slots.complete() or bool(self.supervisor.faults)

    def _complete_tick(self, k: int, have_feedback: bool) -> bool:
        """Run the application on this tick's feedback and send the commands.

        Without valid feedback (missing, or rejected by the application as implausible) the last
        command is held, for at most ``params.hold_ticks`` consecutive ticks; one more and the
        supervisor faults (:class:`~canrig.firmware_py.hold.HoldPolicy`).

        :returns: whether a fresh command was computed.
        :raises DriveFault: when a drive faulted or the hold limit is exceeded.
        """
        sup, res = self.supervisor, self.result
        if sup.faulted:
            raise DriveFault(sup.faults[-1].detail)
        counter = self._last_counter
        reason = "missing"
        self.slots.consumed = True
        if have_feedback:
            t0 = self._perf()
            try:
                torques, row = self.app.tick(k, k * self.period_s, self._feedback)
            except FrameError as exc:  # implausible sample; the application's state is untouched
                res.frames_rejected[exc.reason] += 1
                reason = exc.reason
            else:
                self.app_time.add(self._perf() - t0)
                self.hold.fresh()
                self._last_torques = torques
                self._send_commands(k, torques, counter)
                res.rows.append(row)
                res.ticks += 1
                return True
        if reason == "missing":
            res.missing_feedback += 1
            self.slots.missed()
        hold = self.hold
        if hold.hold():
            sup.fault(FaultReason.FEEDBACK_LOST, k, detail=hold.lost_detail(reason), detection_ticks=hold.held)
            raise DriveFault(sup.faults[-1].detail)
        res.held_ticks += 1
        # held: out at once, without taking in what arrived after the deadline first, so that
        # feedback which missed its tick is recorded (and dispatched, as stale) after the command
        # it missed; the trace's order alone then says which ticks held (what replay reproduces)
        self._send_commands(k, self._last_torques, counter, drain=False)
        return False

    def _send_commands(self, k: int, torques: list[float], counter: int, *, drain: bool = True) -> None:
        """The torque command of every node, and the heartbeat when it is due, as one burst."""
        torque = self.tx.torque
        msgs = [torque(node, tau, counter) for node, tau in zip(self.app.node_ids, torques)]
        if k >= self._next_heartbeat:  # due; a tick skipped in real time passes it to the next one
            msgs.append(self.tx.heartbeat(NmtState.operational))
            every = self.params.heartbeat_every
            self._next_heartbeat = (k // every + 1) * every
        self._send(*msgs, drain=drain)

    def _report_progress(self, k: int) -> None:
        if len(self._queue) >= self._queue_limit:
            self._flush_full()  # type: ignore[misc]
        if self.checkpoint is not None:
            self.checkpoint()
        if (k + 1) % self.progress_every:
            return
        if self.progress is not None:
            self.progress(k + 1, self.ticks)
        if self.should_abort is not None:
            reason = self.should_abort()
            if reason:
                raise DriveFault(reason)

    def _shutdown(self) -> None:
        """Disable every drive that is (or may be) enabled; never raises (and Ctrl-C waits)."""
        self.checkpoint = None  # the safe stop itself is not interrupted
        sup = self.supervisor
        if sup.phase is not Phase.FAULT:
            sup.phase = Phase.STOPPING
        active = (PowerState.OPERATION_ENABLED, PowerState.SWITCHED_ON)
        targets = [n for n, s in sup.drive_state.items() if s in active]
        try:
            # each kind as one burst, out at once (as a held command): what arrived after the decision
            # to stop, a drive's answer to the first controlword included, is taken in (and recorded)
            # after the frames the decision sent, whatever the transport's timing
            if sup.faulted and self._tick is not None:  # zero torque first, then disable
                self._send(*(self.tx.torque(node, 0.0, self._last_counter) for node in targets), drain=False)
            self._send(
                *(self.tx.controlword(node, Controlword.shutdown, self._last_counter) for node in targets), drain=False
            )
            if targets:
                self._tick = self.slots.tick = None
                self._pump(lambda: all(sup.drive_state[n] not in active for n in targets), "statusword after shut-down")
        except Exception as exc:  # noqa: BLE001 - a dead transport raises whatever it raises
            sup.faults.append(
                Fault(FaultReason.SHUTDOWN_UNCONFIRMED, detail=f"{type(exc).__name__}: {exc}", cause=type(exc))
            )
        sup.phase = Phase.SAFE_STOP if sup.faulted else Phase.STOPPED

    def _run_ticks(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _prepare(self) -> None:
        """Hook before start-up (the real-time loop enters its scheduling and GC regime here)."""

    def _release(self) -> None:
        """Hook after shut-down, always called when :meth:`_prepare` was."""

    def run(self) -> LoopResult:
        """Start up, run every tick, shut down; faults end up in :attr:`LoopResult.faults`."""
        res = self.result
        sup = self.supervisor
        try:
            self.app.preflight()
        except StartupRefused as exc:
            res.refused = str(exc)
            return res
        try:
            self._prepare()
            self._startup()
            self._run_ticks()
        except BringupRefused as exc:  # a drive disagreed before any torque was possible
            res.refused = str(exc)
        except KeyboardInterrupt:
            res.interrupted = True
        except Exception as exc:  # noqa: BLE001 - a bug in a law must not leave the drives enabled
            record_fault(sup, self._tick, exc)  # which fault it is: canrig.firmware_py.faultmap
        finally:
            try:
                self._shutdown()
            except KeyboardInterrupt:
                res.interrupted = True
            finally:
                self._release()
            res.faults = list(sup.faults)
            res.app_us = self.app_time.summary_us()
        return res


class LockstepLoop(ControlLoop):
    """SYNC k+1 as soon as command k is out (:ref:`timing-lockstep`)."""

    def _run_ticks(self) -> None:
        timeout = self.params.response_timeout_s
        for k in range(self.ticks):
            self._begin_tick(k)
            ok = self._pump_until(self._feedback_complete, self.clock() + timeout)
            self._complete_tick(k, ok)
            self._report_progress(k)
