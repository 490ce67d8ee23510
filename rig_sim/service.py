"""The thin I/O layer of the rig: frames from a python-can bus into a :class:`RigNode` and back.

Two ways to drive it: :meth:`RigService.service` drains whatever is queued without blocking
(the in-process rig of lockstep runs, called by the controller while it waits), and
:meth:`RigService.serve` blocks on the bus until told to stop (the rig as its own process).
"""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Callable

import can

from dbc.codec import get_codec
from rig_sim.node import RigNode

__all__ = ["RigService"]


class RigService:
    """Connect *node* to *bus*.

    :param bus: any python-can bus (virtual, remote, socketcan ...).
    :param node: the rig node that handles the frames.
    """

    def __init__(self, bus: can.BusABC, node: RigNode) -> None:
        self.bus = bus
        self.node = node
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

    def serve(self, should_stop: Callable[[], bool] | threading.Event, poll_s: float = 0.05) -> None:
        """Block on the bus and handle frames until *should_stop* says so."""
        stop = should_stop.is_set if isinstance(should_stop, threading.Event) else should_stop
        recv, handle = self.bus.recv, self.node.handle
        while not stop():
            msg = recv(poll_s)
            if msg is None:
                continue
            replies = handle(msg)
            if replies:
                self._send_all(replies)

    def metrics(self) -> dict:
        """Node counters plus frames sent."""
        m = self.node.metrics()
        m["frames_sent"] = dict(sorted(self.tx.items()))
        return m
