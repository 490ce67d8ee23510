"""The thin I/O layer of the rig: frames from a python-can bus into a :class:`RigNode` and back.

Two ways to drive it: :meth:`RigService.service` drains whatever is queued without blocking
(the in-process rig of lockstep runs, called by the controller while it waits), and
:meth:`RigService.serve` blocks on the bus until told to stop (the rig as its own process).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable

import can

from dbc.codec import get_codec
from rig_sim.node import RigNode

__all__ = ["RigService", "BusLost"]


class BusLost(ConnectionError):
    """The rig's bus connection failed; every enabled drive was faulted."""


class RigService:
    """Connect *node* to *bus*.

    :param bus: any python-can bus (virtual, remote, socketcan ...).
    :param node: the rig node that handles the frames.
    """

    def __init__(self, bus: can.BusABC, node: RigNode, sync_timeout_s: float | None = None) -> None:
        self.bus = bus
        self.node = node
        #: Wall time without SYNC after which enabled drives fault (s); from the setup by default.
        self.sync_timeout_s = node.setup.sync_timeout_s if sync_timeout_s is None else sync_timeout_s
        self.tx: Counter[str] = Counter()
        self._names = {fid: mc.name for fid, mc in get_codec().by_id.items()}

    def _send_all(self, frames: list[can.Message]) -> None:
        for msg in frames:
            self.bus.send(msg)
            self.tx[self._names.get(msg.arbitration_id, hex(msg.arbitration_id))] += 1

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

    def serve(self, should_stop: Callable[[], bool] | threading.Event, poll_s: float | None = None) -> None:
        """Block on the bus and handle frames until *should_stop* says so.

        Runs the SYNC-loss watchdog: while a drive is enabled, no SYNC for :attr:`sync_timeout_s`
        of wall time faults it (zero torque, EMCY). A failing bus faults every enabled drive and
        raises :class:`BusLost`.

        :param poll_s: longest block on the bus (s); default a fifth of the SYNC timeout.
        """
        stop = should_stop.is_set if isinstance(should_stop, threading.Event) else should_stop
        node = self.node
        recv, handle = self.bus.recv, node.handle
        timeout = self.sync_timeout_s
        poll = min(0.05, timeout / 5) if poll_s is None else poll_s
        clock = time.monotonic
        last_sync = clock()
        armed = False  # armed by the first SYNC while a drive is enabled (CiA 301)
        sync_id = 0x080
        while not stop():
            try:
                msg = recv(poll)
            except Exception as exc:  # noqa: BLE001 - any transport failure is a lost bus
                node.bus_lost(f"{type(exc).__name__}: {exc}")
                raise BusLost(f"bus connection lost: {type(exc).__name__}: {exc}") from exc
            now = clock()
            if msg is None:
                if armed and now - last_sync > timeout:
                    if node.any_enabled:
                        self._send_all(node.sync_lost(now - last_sync))
                    armed = False
                continue
            if msg.arbitration_id == sync_id and not msg.is_extended_id:
                last_sync = now
                armed = node.any_enabled
            replies = handle(msg)
            if replies:
                try:
                    self._send_all(replies)
                except Exception as exc:  # noqa: BLE001
                    node.bus_lost(f"{type(exc).__name__}: {exc}")
                    raise BusLost(f"bus connection lost: {type(exc).__name__}: {exc}") from exc

    def metrics(self) -> dict:
        """Node counters plus frames sent."""
        m = self.node.metrics()
        m["frames_sent"] = dict(sorted(self.tx.items()))
        return m
