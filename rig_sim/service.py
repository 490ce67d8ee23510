"""The thin I/O layer of the rig: frames from a python-can bus into a :class:`RigNode` and back.

Two ways to drive it: :meth:`RigService.service` drains whatever is queued without blocking
(the in-process rig of lockstep runs, called by the controller while it waits), and
:meth:`RigService.serve` blocks on the bus until told to stop (the rig as its own process).
"""

from __future__ import annotations

import gc
import math
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import can

from canrig.dbc.canopen import NmtState
from canrig.dbc.codec import get_codec
from canrig.rig_sim.node import RigNode
from canrig.runtime.errors import CanrigError
from canrig.runtime.hops import HopLog

__all__ = ["RIG_HOPS", "BusLost", "RigService"]

#: The rig's hops (``canrig hops``): a tick's SYNC received, physics done, frames built, sent.
RIG_HOPS = ("sync_in", "physics_done", "frames_built", "fb_sent")


class BusLost(CanrigError, ConnectionError):
    """The rig's bus connection failed; every enabled drive was faulted."""


class RigService:
    """Connect *node* to *bus*.

    :param bus: any python-can bus (virtual, remote, socketcan ...).
    :param node: the rig node that handles the frames.
    """

    def __init__(self, bus: can.BusABC, node: RigNode, sync_timeout_s: float | None = None) -> None:
        self.bus = bus
        self.node = node
        #: Wall time without SYNC after which enabled drives fault (s); ``None``: what the bus
        #: configured (:attr:`RigNode.sync_timeout_s`: 0x1006 times the rig's SYNC-loss periods in
        #: real time, 0x2F11 when the master said it runs in lockstep).
        self.sync_timeout_s = sync_timeout_s
        self.tx: Counter[str] = Counter()
        self._names = {fid: mc.name for fid, mc in get_codec().by_id.items()}

    def _send_all(self, frames: list[can.Message]) -> None:
        send, tx, names = self.bus.send, self.tx, self._names
        for msg in frames:
            send(msg)
            fid = msg.arbitration_id
            tx[names.get(fid) or hex(fid)] += 1

    def _send_beats(self, frames: list[can.Message]) -> None:
        try:
            self._send_all(frames)
        except Exception as exc:
            self.node.bus_lost(f"{type(exc).__name__}: {exc}")
            raise BusLost(f"bus connection lost: {type(exc).__name__}: {exc}") from exc

    def start(self) -> None:
        """Announce the nodes (boot-up heartbeats)."""
        self._send_all(self.node.boot())

    def service(self) -> int:
        """Handle every frame already queued on the bus, without blocking.

        :returns: the number of frames handled.
        """
        n = 0
        recv, handle = self.bus.recv, self.node.handle
        while True:
            msg = recv(0.0)
            if msg is None:
                return n
            n += 1
            replies = handle(msg)
            if replies:
                self._send_all(replies)

    def serve(
        self,
        should_stop: Callable[[], bool] | threading.Event,
        poll_s: float | None = None,
        hops: HopLog | None = None,
        wall_clock: bool = True,
    ) -> None:
        """Block on the bus and handle frames until *should_stop* says so.

        Runs the wall-time watchdogs. SYNC loss: while a drive is enabled, no SYNC for the SYNC-loss
        time faults it (zero torque, EMCY); the bus receive waits until that deadline, so the fault
        comes on time, not a poll later. Heartbeat consumer (CiA 301, 0x1016), unless the master
        said it runs in lockstep (then the node counts it in SYNC periods): armed by the first
        controller heartbeat, no heartbeat for the consumer time faults an enabled drive. A failing
        bus faults every enabled drive and raises :class:`BusLost`.

        :param poll_s: longest block on the bus (s); default 50 ms (less when a watchdog is due).
        :param wall_clock: the drives' heartbeat producer runs on the wall clock (CiA 301, 0x1017,
            from power-on, in every NMT state) unless the master said it runs in lockstep (0x2F10 = 1);
            ``False``: with the SYNC, in simulated time (a rig serving a lockstep run, whose trace
            must not depend on the wall clock).
        :param hops: mark, per tick, when its SYNC arrived, the physics was done, its frames were
            built and sent (:data:`RIG_HOPS`; ``canrig hops``). The I/O layer reads the clock; the
            node does not.
        """
        stop = should_stop.is_set if isinstance(should_stop, threading.Event) else should_stop
        node = self.node
        physics_done = [0.0]
        if hops is not None and node.world.advance is not None:
            advance, perf = node.world.advance, time.perf_counter

            def timed_advance(*args: Any) -> list[float]:
                x: list[float] = advance(*args)
                physics_done[0] = perf()
                return x

            node.world.advance = timed_advance
        recv, handle = self.bus.recv, node.handle
        poll = 0.05 if poll_s is None else poll_s
        clock = time.monotonic
        last_sync = clock()
        armed = False  # armed by the first SYNC while a drive is enabled (CiA 301)
        operational = node.nmt_state is NmtState.operational
        last_beat: float | None = None  # the heartbeat consumer is armed by the first heartbeat
        expired = False
        sync_id = get_codec()["SYNC"].frame_id
        beat_id = get_codec()["HEARTBEAT_CONTROLLER"].frame_id
        node.use_wall_clock(wall_clock)
        while not stop():
            timeout = node.sync_timeout_s if self.sync_timeout_s is None else self.sync_timeout_s
            wait = poll
            if armed:
                wait = max(0.0, min(poll, last_sync + timeout - clock()))
            if node.wall_heartbeat:
                beats = node.on_clock(clock())
                if beats:
                    self._send_beats(beats)
                due = node.heartbeats.next_due()
                if due is not None:
                    wait = max(0.0, min(wait, due - clock()))
            try:
                msg = recv(wait)
            except Exception as exc:
                node.bus_lost(f"{type(exc).__name__}: {exc}")
                raise BusLost(f"bus connection lost: {type(exc).__name__}: {exc}") from exc
            now = clock()
            if armed and now - last_sync > timeout:
                if node.any_enabled:
                    self._send_all(node.sync_lost(now - last_sync))
                armed = False
            if last_beat is not None and not node.timing.lockstep:
                since = now - last_beat
                for n, ms in node.timing.consumer_ms.items():
                    if ms and since > ms / 1000.0 and node.drives[n].enabled:
                        self._send_all(node.heartbeat_lost(n, since))
                        expired = True
                if expired:
                    last_beat, expired = None, False  # CiA 301: the event once; the next heartbeat re-arms it
            if msg is None:
                continue
            is_sync = msg.arbitration_id == sync_id and not msg.is_extended_id
            if is_sync:
                last_sync = now
                armed = node.any_enabled
                if hops is not None:
                    t_in, physics_done[0] = time.perf_counter(), math.nan
            elif msg.arbitration_id == beat_id and not msg.is_extended_id:
                last_beat = now
            replies = handle(msg)
            if msg.arbitration_id == 0 and node.nmt_state is not NmtState.operational:
                # NMT reset (or a stop) of this node: its consumer waits for the next master's first
                # heartbeat (CiA 301); the last master's must not count against the next one
                last_beat = None
            if msg.arbitration_id == 0 and node.nmt_state is NmtState.operational and not operational:
                # NMT start built the PDO codecs from the mappings: exempt them from the collector's
                # full passes too, before the SYNCs come (as quiet_gc does for the start-up's objects)
                gc.collect()
                gc.freeze()
            operational = node.nmt_state is NmtState.operational
            if is_sync and hops is not None:
                t_built = time.perf_counter()
            if replies:
                try:
                    self._send_all(replies)
                except Exception as exc:
                    node.bus_lost(f"{type(exc).__name__}: {exc}")
                    raise BusLost(f"bus connection lost: {type(exc).__name__}: {exc}") from exc
            if is_sync and hops is not None:
                tick = node.periods
                hops.mark(0, tick, t_in)
                hops.mark(1, tick, physics_done[0])
                hops.mark(2, tick, t_built)
                hops.mark(3, tick)

    def metrics(self) -> dict[str, Any]:
        """Node counters plus frames sent."""
        m = self.node.metrics()
        m["frames_sent"] = dict(sorted(self.tx.items()))
        return m
