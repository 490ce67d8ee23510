"""``canrig_direct``: a lean in-process CAN bus for python-can, registered as a python-can interface.

``can.Bus(interface="canrig_direct", channel="x")`` opens a connection to channel ``x`` of this
process, like python-can's ``virtual`` interface, and every other connection on that channel
receives what it sends, in order. It differs from ``virtual`` where ``virtual`` pays for
generality a lockstep run never uses (measured by ``canrig bench``):

- **no copy**: the receivers get the sender's :class:`can.Message` object itself (``virtual``
  deep-copies it once per receiver). A frame on this bus is read-only by convention: neither the
  sender nor a receiver may change a message after it was sent. The bus sets one field, as
  ``virtual`` does on its copies: ``timestamp`` (``time.time()`` when it is sent; the message
  object is the sender's, so the sender sees it too), unless ``preserve_timestamps=True``. A
  received message keeps the sender's ``channel`` and ``is_rx``.
- **no lock on the data path**: each connection's receive queue is a :class:`collections.deque`,
  whose ``append`` and ``popleft`` are atomic in CPython; a receiver that finds its queue empty and
  is asked to wait sleeps on the channel's condition variable, which a sender touches only when
  somebody waits. So one thread driving both nodes (lockstep) takes no lock at all, and a rig
  thread blocking in ``recv(timeout)`` (real time, ``--rig inproc``) is woken by the next frame.
- **no receive overhead**: ``recv`` returns the head of the queue directly when no filters are
  set; with filters, or when it has to wait, it goes through :meth:`can.BusABC.recv`.

Delivery is reliable and ordered, unbounded, without arbitration or bit timing (as ``virtual``).
The registration is the ``can.interface`` entry point in ``pyproject.toml``
(``canrig_direct = "canrig.runtime.directbus:DirectBus"``), which python-can 4 reads when
``can.interfaces`` is first imported.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any

import can
from can.typechecking import AutoDetectedConfig, Channel

__all__ = ["INTERFACE", "DirectBus"]

#: The python-can interface name (``can.Bus(interface=INTERFACE, ...)``).
INTERFACE = "canrig_direct"


class _Channel:
    """The connections of one channel and the condition receivers wait on."""

    __slots__ = ("buses", "cond", "waiters")

    def __init__(self) -> None:
        self.buses: list[DirectBus] = []
        self.cond = threading.Condition(threading.Lock())
        #: Receivers blocked in ``recv``; read without the lock by senders (see ``send``).
        self.waiters = 0


_now = time.time
_channels: dict[Channel, _Channel] = {}
_channels_lock = threading.Lock()


class DirectBus(can.BusABC):
    """One connection to an in-process channel.

    :param channel: any hashable name; connections with equal names share the bus.
    :param receive_own_messages: also deliver what this connection sends to itself.
    :param preserve_timestamps: leave ``timestamp`` as the sender set it (default: stamp it with
        ``time.time()`` at send, as python-can's ``virtual`` bus does).
    :param can_filters: python-can filters (see :meth:`can.BusABC.set_filters`); applied in
        :meth:`recv`, at the cost of the slow path.
    :param kwargs: accepted and ignored (``bitrate`` and the like mean nothing here).
    """

    #: Only :class:`can.CanError` escapes ``send``/``recv`` (the loop's BusIO need not wrap them).
    raises_can_errors_only = True

    def __init__(
        self,
        channel: Channel = "canrig-direct",
        receive_own_messages: bool = False,
        can_filters: can.typechecking.CanFilters | None = None,
        preserve_timestamps: bool = False,
        **kwargs: Any,
    ) -> None:
        self._queue: deque[can.Message] = deque()
        self._stamp = not preserve_timestamps
        #: The receive queues a send goes to (the other connections', and ours if asked).
        self._targets: tuple[deque[can.Message], ...] = ()
        self.receive_own_messages = receive_own_messages
        self.channel_id = channel
        self.channel_info = f"canrig direct bus, channel {channel!r}"
        self._open = True
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)
        with _channels_lock:
            ch = _channels.get(channel)
            if ch is None:
                ch = _channels[channel] = _Channel()
            ch.buses.append(self)
            self._ch = ch
            _retarget(ch)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Queue *msg* (the object itself) for every other connection on the channel.

        :raises can.CanOperationError: if this connection is shut down.
        """
        if not self._open:
            raise can.CanOperationError("Cannot operate on a closed bus")
        if self._stamp:
            msg.timestamp = _now()
        for q in self._targets:
            q.append(msg)
        ch = self._ch
        if ch.waiters:  # somebody sleeps in recv: wake them (they re-check their queue)
            with ch.cond:
                ch.cond.notify_all()

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame, or ``None`` after *timeout* seconds (``None``: wait for ever).

        :raises can.CanOperationError: if this connection is shut down.
        """
        q = self._queue
        if self._filters is None and self._open:
            if q:
                return q.popleft()
            if timeout == 0.0:
                return None
        return super().recv(timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._open:
            raise can.CanOperationError("Cannot operate on a closed bus")
        q = self._queue
        if q:
            return q.popleft(), False
        if timeout == 0.0:
            return None, False
        ch = self._ch
        with ch.cond:
            ch.waiters += 1
            try:
                # a sender reads ``waiters`` after appending: if it saw 0, we see its frame here
                if not q:
                    ch.cond.wait(timeout)
            finally:
                ch.waiters -= 1
        if q:
            return q.popleft(), False
        return None, False

    def shutdown(self) -> None:
        """Leave the channel (idempotent); frames still queued are dropped."""
        super().shutdown()
        if not self._open:
            return
        self._open = False
        with _channels_lock:
            ch = self._ch
            ch.buses.remove(self)
            if ch.buses:
                _retarget(ch)
            else:
                del _channels[self.channel_id]
        self._targets = ()
        self._queue.clear()

    @staticmethod
    def _detect_available_configs() -> list[AutoDetectedConfig]:
        """The channels open in this process."""
        with _channels_lock:
            names = list(_channels)
        return [{"interface": INTERFACE, "channel": name} for name in names]


def _retarget(ch: _Channel) -> None:
    """Recompute every connection's targets after one joined or left (holding ``_channels_lock``)."""
    for bus in ch.buses:
        bus._targets = tuple(b._queue for b in ch.buses if b is not bus or bus.receive_own_messages)
