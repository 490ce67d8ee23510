"""The controller's thin I/O layer: a fixed-rate loop on a python-can bus.

Lockstep mode (SPEC section 2): for tick k the loop sends SYNC k, waits for that tick's feedback
frame of every node, runs the application, and sends the torque commands, which the drives apply
from SYNC k+1. Then SYNC k+1 goes out at once: a run is as fast as the machine allows and its
trace (ids and data) is the same on every run and every transport.

Around the ticks the supervisor's sequences run: NMT start, the CiA 402 enable sequence driven by
the statuswords, and at the end (or on a fault) the drives are shut down. No exception escapes:
every fault ends the run through the safe stop and is reported in :class:`LoopResult`.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can

from dbc.canopen import NMT, Controlword, NmtState, PowerState
from dbc.codec import get_codec
from dbc.e2e import sync_counter
from dbc.errors import FrameError
from firmware_py.apps.base import App
from firmware_py.config import ControllerParams
from firmware_py.decode import FeedbackFrames
from firmware_py.encode import CommandFrames
from firmware_py.errors import DriveFault, StartupRefused, WatchdogTimeout
from firmware_py.supervisor import Phase, Supervisor

__all__ = ["LoopResult", "LockstepLoop"]


@dataclass
class LoopResult:
    """What a run did, for metrics and the run folder."""

    ticks: int = 0
    rows: list[tuple] = field(default_factory=list)
    columns: tuple[str, ...] = ()
    frames_sent: Counter = field(default_factory=Counter)
    frames_received: Counter = field(default_factory=Counter)
    frames_rejected: Counter = field(default_factory=Counter)
    faults: list[dict[str, Any]] = field(default_factory=list)
    deadline_misses: int = 0
    interrupted: bool = False
    refused: str | None = None

    @property
    def faulted(self) -> bool:
        """The run ended on a fault (or was refused before it started)."""
        return bool(self.faults) or self.refused is not None


class LockstepLoop:
    """Run *app* for *ticks* ticks on *bus* in lockstep.

    :param bus: any python-can bus the drives (or the rig) answer on.
    :param app: the controller application.
    :param rate_hz: control rate; tick k has nominal time k / rate_hz.
    :param ticks: number of SYNCs to send.
    :param params: watchdog and heartbeat settings.
    :param idle: called while waiting for frames (an in-process rig services its bus here).
    :param clock: monotonic clock for the watchdogs (injected; seconds).
    :param progress: called as ``progress(k, ticks)`` every ``progress_every`` ticks.
    """

    def __init__(
        self,
        bus: can.BusABC,
        app: App,
        *,
        rate_hz: float,
        ticks: int,
        params: ControllerParams,
        idle: Callable[[], object] | None = None,
        clock: Callable[[], float] = time.monotonic,
        progress: Callable[[int, int], None] | None = None,
        progress_every: int = 250,
    ) -> None:
        self.bus = bus
        self.app = app
        self.period_s = 1.0 / rate_hz
        self.ticks = ticks
        self.params = params
        self.idle = idle
        self.clock = clock
        self.progress = progress
        self.progress_every = max(1, progress_every)
        self.tx = CommandFrames(app.node_ids)
        self.rx = FeedbackFrames(app.node_ids)
        self.supervisor = Supervisor(app.node_ids)
        self.result = LoopResult(columns=app.columns)
        self._names = {fid: mc.name for fid, mc in get_codec().by_id.items()}
        self._feedback: dict[int, tuple] = {}
        self._expect_counter = 0
        self._last_counter = 0
        self._tick: int | None = None

    # -- bus primitives ---------------------------------------------------------------------
    def _send(self, msg: can.Message) -> None:
        self.bus.send(msg)
        self.result.frames_sent[self._names[msg.arbitration_id]] += 1

    def _dispatch(self, msg: can.Message) -> None:
        res = self.result
        try:
            rx = self.rx.parse(msg)
        except FrameError as exc:
            res.frames_rejected[exc.reason] += 1
            return
        if rx is None:
            return
        res.frames_received[rx.name] += 1
        kind, values = rx.kind, rx.values
        if kind == "encoders" or kind == "joint_position":
            if values[-1] != self._expect_counter or self._tick is None:
                res.frames_rejected["stale"] += 1
                return
            self._feedback[rx.node] = values
        elif kind == "status":
            self.supervisor.on_status(rx.node, int(values[0]), int(values[2]), self._tick)
        elif kind == "emcy":
            self.supervisor.on_emcy(rx.node, int(values[0]), int(values[3]), self._tick)

    def _pump(self, done: Callable[[], bool], what: str) -> None:
        """Receive and dispatch frames until *done()*; the watchdog raises after the timeout."""
        timeout = self.params.response_timeout_s
        deadline = self.clock() + timeout
        idle, recv, dispatch = self.idle, self.bus.recv, self._dispatch
        while not done():
            if idle is not None:
                idle()
                msg = recv(0.0)
            else:
                msg = recv(min(0.05, max(0.0, deadline - self.clock())))
            if msg is not None:
                dispatch(msg)
            elif self.clock() > deadline:
                raise WatchdogTimeout(f"no {what} within {timeout:g} s")

    # -- sequences --------------------------------------------------------------------------
    def _startup(self) -> None:
        sup = self.supervisor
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

    def _run_tick(self, k: int) -> None:
        counter = sync_counter(k)
        self._tick = k
        self._expect_counter = counter
        self._feedback.clear()
        self._send(self.tx.sync(counter))
        self._last_counter = counter
        nodes = self.app.node_ids
        fb = self._feedback
        sup = self.supervisor
        self._pump(lambda: len(fb) == len(nodes) or sup.faulted, f"feedback for tick {k}")
        if sup.faulted:
            raise DriveFault(sup.faults[-1]["detail"])
        torques, row = self.app.tick(k, k * self.period_s, fb)
        for node, tau in zip(nodes, torques):
            self._send(self.tx.torque(node, tau, counter))
        if k % self.params.heartbeat_every == 0:
            self._send(self.tx.heartbeat(NmtState.operational))
        self.result.rows.append(row)
        self.result.ticks = k + 1
        if self.progress is not None and (k + 1) % self.progress_every == 0:
            self.progress(k + 1, self.ticks)

    def _shutdown(self) -> None:
        """Disable every drive that is (or may be) enabled; never raises."""
        sup = self.supervisor
        if sup.phase is not Phase.FAULT:
            sup.phase = Phase.STOPPING
        targets = [n for n, s in sup.drive_state.items()
                   if s in (PowerState.OPERATION_ENABLED, PowerState.SWITCHED_ON)]
        try:
            for node in targets:
                self._send(self.tx.controlword(node, Controlword.shutdown, self._last_counter))
            if targets:
                self._tick = None
                self._pump(lambda: all(sup.drive_state[n] not in (PowerState.OPERATION_ENABLED,
                                                                   PowerState.SWITCHED_ON) for n in targets),
                           "statusword after shut-down")
        except (WatchdogTimeout, can.CanError, OSError) as exc:
            sup.faults.append({"reason": "shutdown_unconfirmed", "tick": None, "node": None, "detail": str(exc)})
        sup.phase = Phase.SAFE_STOP if sup.faulted else Phase.STOPPED

    # -- entry point ------------------------------------------------------------------------
    def run(self) -> LoopResult:
        """Start up, run every tick, shut down. Never raises except for KeyboardInterrupt
        arriving during the shut-down itself; faults end up in :attr:`LoopResult.faults`."""
        res = self.result
        sup = self.supervisor
        try:
            self.app.preflight()
        except StartupRefused as exc:
            res.refused = str(exc)
            return res
        try:
            self._startup()
            for k in range(self.ticks):
                self._run_tick(k)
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
            self._shutdown()
            res.faults = list(sup.faults)
        return res
