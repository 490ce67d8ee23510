"""The loop's view of a python-can bus: send and receive, with any transport failure raised as
python-can's own :class:`can.CanOperationError`.

Transports raise what they raise when the link dies (python-can-remote's websocket raises its own
``WebsocketClosed``, sockets raise ``OSError``); the loop must tell a dead bus from a bug in a law,
so everything a bus call raises, except python-can's errors and ``KeyboardInterrupt``, becomes a
``CanOperationError`` naming the original.
"""

from __future__ import annotations

from collections.abc import Callable

import can

__all__ = ["BusIO"]


class BusIO:
    """``send``/``recv`` of *bus*, failures normalised to :class:`can.CanError`.

    A bus class that declares ``raises_can_errors_only = True`` (canrig's ``direct`` bus) raises
    nothing but python-can's errors already: its own ``send``/``recv`` are used as they are, without
    the wrapper's extra call per frame.
    """

    __slots__ = ("_recv", "_send", "recv", "send")

    #: Transmit a frame (raises :class:`can.CanError` only).
    send: Callable[[can.Message], None]
    #: The next frame or ``None`` after the timeout (raises :class:`can.CanError` only).
    recv: Callable[[float | None], can.Message | None]

    def __init__(self, bus: can.BusABC) -> None:
        self._send = bus.send
        self._recv = bus.recv
        if getattr(type(bus), "raises_can_errors_only", False):
            self.send, self.recv = bus.send, bus.recv
        else:
            self.send, self.recv = self._checked_send, self._checked_recv

    def _checked_send(self, msg: can.Message) -> None:
        """Transmit *msg*.

        :raises can.CanError: if the bus cannot send (whatever the transport raised).
        """
        try:
            self._send(msg)
        except can.CanError:
            raise
        except Exception as exc:
            raise can.CanOperationError(f"send failed: {type(exc).__name__}: {exc}") from exc

    def _checked_recv(self, timeout: float | None) -> can.Message | None:
        """The next frame, or ``None`` after *timeout* seconds.

        :raises can.CanError: if the bus cannot receive (whatever the transport raised).
        """
        try:
            return self._recv(timeout)
        except can.CanError:
            raise
        except Exception as exc:
            raise can.CanOperationError(f"receive failed: {type(exc).__name__}: {exc}") from exc
