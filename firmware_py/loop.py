"""The controller's thin I/O layer: the fixed-rate loop on a python-can bus.

:class:`ControlLoop` holds what every mode shares: frame dispatch into the supervisor and the
feedback slots, the boot/enable sequence (wait for the nodes' boot-up heartbeats, NMT start, the
CiA 402 enable sequence driven by the statuswords), the shut-down, and a trace sink that sees
every frame the controller sends or receives, in that order.

:class:`LockstepLoop` (SPEC section 2): for tick k it sends SYNC k, waits for that tick's feedback
frame of every node, runs the application and sends the torque commands, which the drives apply
from SYNC k+1; then SYNC k+1 goes out at once. A run is as fast as the machine allows and its
trace (ids and data) is the same on every run and every transport. Real time:
:mod:`firmware_py.realtime`.

No exception escapes :meth:`ControlLoop.run`: every fault ends the run through the safe stop and
is reported in :class:`LoopResult`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import can

from dbc.canopen import NMT, Controlword, NmtState, PowerState
from dbc.codec import get_codec
from dbc.e2e import sync_counter
from dbc.errors import FrameError
from firmware_py.apps.base import App
from firmware_py.busio import BusIO
from firmware_py.config import ControllerParams
from firmware_py.decode import FeedbackFrames
from firmware_py.encode import CommandFrames
from firmware_py.errors import DriveFault, StartupRefused, WatchdogTimeout
from firmware_py.result import LoopResult
from firmware_py.supervisor import Phase, Supervisor

__all__ = ["FrameSink", "LoopResult", "ControlLoop", "LockstepLoop", "BOOT_MODES"]

#: How the loop learns that the nodes are up: ``wait`` for their boot-up heartbeats (a rig we
#: started), or ``reset`` them with NMT reset-communication first (nodes that booted long ago).
BOOT_MODES = ("wait", "reset")


class FrameSink(Protocol):
    """Where the loop reports every frame it sends (``tx=True``) or receives, in order."""

    def on_frame(self, msg: can.Message, tx: bool) -> None: ...

    def service(self, budget_s: float) -> None:
        """Housekeeping that fits in *budget_s* seconds (called while the loop waits)."""


class ControlLoop:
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
    """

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
        self.idle = idle
        self.clock = clock
        self.progress = progress
        self.progress_every = max(1, progress_every)
        self.should_abort = should_abort
        self.checkpoint = checkpoint
        self.tx = CommandFrames(app.node_ids)
        self.rx = FeedbackFrames(app.node_ids)
        self.supervisor = Supervisor(app.node_ids)
        self.result = LoopResult(columns=app.columns)
        self._names = {fid: mc.name for fid, mc in get_codec().by_id.items()}
        self._feedback: dict[int, tuple] = {}
        self._booted: set[int] = set()
        self._expect_counter = 0
        self._last_counter = 0
        self._tick: int | None = None
        self._held = 0
        self._consumed = False  # this tick's feedback went into the application already
        self._last_torques: list[float] = [0.0] * len(app.node_ids)

    # -- bus primitives ---------------------------------------------------------------------
    def _send(self, *msgs: can.Message) -> None:
        """Send *msgs* back to back, after taking in what has already arrived: the sink then sees
        every frame in bus order."""
        recv, dispatch = self.io.recv, self._dispatch
        while (pending := recv(0.0)) is not None:
            dispatch(pending)
        send, sent, names, sink = self.io.send, self.result.frames_sent, self._names, self.sink
        for msg in msgs:
            send(msg)
            sent[names[msg.arbitration_id]] += 1
            if sink is not None:
                sink.on_frame(msg, True)

    def _dispatch(self, msg: can.Message) -> None:
        if self.sink is not None:
            self.sink.on_frame(msg, False)
        res = self.result
        try:
            rx = self.rx.parse(msg)
        except FrameError as exc:
            res.frames_rejected[exc.reason] += 1
            return
        if rx is None:
            res.frames_ignored += 1
            return
        res.frames_received[rx.name] += 1
        kind, values = rx.kind, rx.values
        if kind == "encoders" or kind == "joint_position":
            if self._tick is None or (rx.counter is not None and rx.counter != self._expect_counter):
                res.frames_rejected["stale"] += 1
                return
            if rx.node in self._feedback or self._consumed:
                res.frames_rejected["duplicate"] += 1
                return
            self._feedback[rx.node] = values
        elif kind == "status":
            self.supervisor.on_status(rx.node, int(values[0]), int(values[2]), self._tick)
        elif kind == "emcy":
            self.supervisor.on_emcy(rx.node, int(values[0]), int(values[3]), self._tick)
        elif kind == "heartbeat" and int(values[0]) == NmtState.boot_up:
            self._booted.add(rx.node)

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
        while not done():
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

    # -- sequences --------------------------------------------------------------------------
    def _boot(self) -> None:
        nodes = set(self.app.node_ids)
        booted = lambda: nodes <= self._booted  # noqa: E731
        if self.boot == "reset":
            self._pump_until(lambda: False, self.clock())  # take what is already queued
            self._booted.clear()
            self._send(self.tx.nmt(NMT.reset_communication, 0))
            self._pump(booted, "boot-up heartbeat from every drive after NMT reset communication")
        else:
            self._pump(booted, "boot-up heartbeat from every drive", self.params.bootup_timeout_s)

    def _startup(self) -> None:
        sup = self.supervisor
        self._boot()
        sup.phase = Phase.PRE_OPERATIONAL
        self._send(self.tx.nmt(NMT.start, 0))
        self._pump(sup.all_known, "statusword from every drive after NMT start")
        sup.phase = Phase.ENABLING
        for _ in range(8):
            if sup.faulted:
                raise DriveFault(sup.faults[-1]["detail"])
            if sup.all_in(PowerState.OPERATION_ENABLED):
                sup.phase = Phase.RUNNING
                return
            step = sup.enable_step()
            before = dict(sup.drive_state)
            for node, cw in step.items():
                self._send(self.tx.controlword(node, cw, self._last_counter))
            self._pump(lambda: any(sup.drive_state[n] is not before[n] for n in step) or sup.faulted,
                       "statusword change during the enable sequence")
        raise DriveFault(f"drives did not reach operation enabled: {sup.drive_state}")

    def _begin_tick(self, k: int) -> None:
        counter = sync_counter(k)
        self._tick = k
        self._expect_counter = counter
        self._feedback.clear()
        self._consumed = False
        self._send(self.tx.sync(counter))
        self._last_counter = counter

    def _feedback_complete(self) -> bool:
        return len(self._feedback) == len(self.app.node_ids) or self.supervisor.faulted

    def _complete_tick(self, k: int, have_feedback: bool) -> bool:
        """Run the application on this tick's feedback and send the commands.

        Without valid feedback (missing, or rejected by the application as implausible) the last
        command is held, for at most ``params.hold_ticks`` consecutive ticks; one more and the
        supervisor faults.

        :returns: whether a fresh command was computed.
        :raises DriveFault: when a drive faulted or the hold limit is exceeded.
        """
        sup, res = self.supervisor, self.result
        if sup.faulted:
            raise DriveFault(sup.faults[-1]["detail"])
        counter = self._last_counter
        reason = "missing"
        self._consumed = True
        if have_feedback:
            try:
                torques, row = self.app.tick(k, k * self.period_s, self._feedback)
            except FrameError as exc:  # implausible sample; the application's state is untouched
                res.frames_rejected[exc.reason] += 1
                reason = exc.reason
            else:
                self._held = 0
                self._last_torques = torques
                self._send_commands(k, torques, counter)
                res.rows.append(row)
                res.ticks += 1
                return True
        if reason == "missing":
            res.missing_feedback += 1
        self._held += 1
        if self._held > self.params.hold_ticks:
            what = "no feedback" if reason == "missing" else f"feedback rejected ({reason})"
            sup.fault("feedback_lost", k, detail=f"{what} for {self._held} consecutive ticks "
                      f"(the last command is held for at most {self.params.hold_ticks})",
                      detection_ticks=self._held)
            raise DriveFault(sup.faults[-1]["detail"])
        res.held_ticks += 1
        self._send_commands(k, self._last_torques, counter)
        return False

    def _send_commands(self, k: int, torques: list[float], counter: int) -> None:
        """The torque command of every node, and the heartbeat when it is due, as one burst."""
        torque = self.tx.torque
        msgs = [torque(node, tau, counter) for node, tau in zip(self.app.node_ids, torques)]
        if k % self.params.heartbeat_every == 0:
            msgs.append(self.tx.heartbeat(NmtState.operational))
        self._send(*msgs)

    def _report_progress(self, k: int) -> None:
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
        """Disable every drive that is (or may be) enabled; never raises."""
        sup = self.supervisor
        if sup.phase is not Phase.FAULT:
            sup.phase = Phase.STOPPING
        active = (PowerState.OPERATION_ENABLED, PowerState.SWITCHED_ON)
        targets = [n for n, s in sup.drive_state.items() if s in active]
        try:
            if sup.faulted and self._tick is not None:
                for node in targets:  # zero torque first, then disable
                    self._send(self.tx.torque(node, 0.0, self._last_counter))
            for node in targets:
                self._send(self.tx.controlword(node, Controlword.shutdown, self._last_counter))
            if targets:
                self._tick = None
                self._pump(lambda: all(sup.drive_state[n] not in active for n in targets),
                           "statusword after shut-down")
        except Exception as exc:  # noqa: BLE001 - a dead transport raises whatever it raises
            sup.faults.append({"reason": "shutdown_unconfirmed", "tick": None, "node": None,
                               "detail": f"{type(exc).__name__}: {exc}"})
        sup.phase = Phase.SAFE_STOP if sup.faulted else Phase.STOPPED

    def _run_ticks(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _prepare(self) -> None:
        """Hook before start-up (the real-time loop enters its scheduling and GC regime here)."""

    def _release(self) -> None:
        """Hook after shut-down, always called when :meth:`_prepare` was."""

    # -- entry point ------------------------------------------------------------------------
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
        except KeyboardInterrupt:
            res.interrupted = True
        except WatchdogTimeout as exc:
            sup.fault("watchdog", self._tick, detail=str(exc))
        except DriveFault as exc:
            if not sup.faulted:
                sup.fault("drive_fault", self._tick, detail=str(exc))
        except (can.CanError, OSError) as exc:
            sup.fault("bus_error", self._tick, detail=f"{type(exc).__name__}: {exc}")
        except Exception as exc:  # a bug in a law must not leave the drives enabled
            sup.fault("internal_error", self._tick, detail=f"{type(exc).__name__}: {exc}")
        finally:
            try:
                self._shutdown()
            except KeyboardInterrupt:
                res.interrupted = True
            finally:
                self._release()
            res.faults = list(sup.faults)
        return res


class LockstepLoop(ControlLoop):
    """SYNC k+1 as soon as command k is out (SPEC section 2, lockstep mode)."""

    def _run_ticks(self) -> None:
        timeout = self.params.response_timeout_s
        for k in range(self.ticks):
            self._begin_tick(k)
            ok = self._pump_until(self._feedback_complete, self.clock() + timeout)
            self._complete_tick(k, ok)
            self._report_progress(k)
