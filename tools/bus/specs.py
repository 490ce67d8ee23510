"""Opening the run's bus connections, whatever the transport.

``direct`` connections share a fresh channel of canrig's lean in-process bus
(:mod:`canrig.runtime.directbus`, python-can interface ``canrig_direct``); ``virtual`` ones a fresh
channel of python-can's own in-process bus; ``remote`` connections go to the
python-can-remote server started for the run (:mod:`canrig.tools.bus.server`); ``external`` ones are
whatever python-can opens for ``interface``/``channel``/``bitrate`` (or its configuration files
and environment when those are empty).
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from typing import Any

import can

from canrig.runtime.directbus import INTERFACE

__all__ = ["IN_PROCESS", "BusSpec", "socketcan_unavailable"]

#: The in-process transports: a send is in every receiver's queue when ``send`` returns.
IN_PROCESS = ("direct", "virtual")


@dataclass
class BusSpec:
    """Where the run's nodes meet: python-can keyword arguments plus a label for messages."""

    kind: str
    interface: str = ""
    channel: str = ""
    bitrate: int = 0

    @classmethod
    def virtual(cls) -> BusSpec:
        """A fresh virtual channel nobody else uses."""
        return cls("virtual", "virtual", f"canrig-{uuid.uuid4().hex[:12]}")

    @classmethod
    def direct(cls) -> BusSpec:
        """A fresh channel of canrig's lean in-process bus nobody else uses."""
        return cls("direct", INTERFACE, f"canrig-{uuid.uuid4().hex[:12]}")

    @property
    def in_process(self) -> bool:
        """Both nodes in this process, delivery synchronous (``direct`` or ``virtual``)."""
        return self.kind in IN_PROCESS

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :func:`can.Bus`."""
        kw: dict[str, Any] = {}
        if self.interface:
            kw["interface"] = self.interface
        if self.channel:
            kw["channel"] = self.channel
        if self.bitrate:
            kw["bitrate"] = self.bitrate
        return kw

    def argv(self) -> list[str]:
        """The same bus as python-can command-line flags (for a child process)."""
        out: list[str] = []
        if self.interface:
            out += ["--interface", self.interface]
        if self.channel:
            out += ["--channel", self.channel]
        if self.bitrate:
            out += ["--bitrate", str(self.bitrate)]
        return out

    def open(self) -> can.BusABC:
        """A new connection.

        :raises OSError or can.CanError: if python-can cannot open it (the message names the bus).
        """
        try:
            return can.Bus(**self.kwargs())
        except (can.CanError, OSError, ValueError, ImportError) as exc:
            raise OSError(f"cannot open bus {self.describe()}: {exc}") from exc

    def describe(self) -> str:
        return f"{self.interface or '(python-can config)'}:{self.channel or '(default)'}"


def socketcan_unavailable(channel: str = "vcan0") -> str | None:
    """Why SocketCAN on *channel* cannot be used here, or ``None`` if it can."""
    import socket

    if not hasattr(socket, "AF_CAN"):
        return "this Python has no socket.AF_CAN"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as exc:
        return f"the kernel has no AF_CAN (socket(AF_CAN) failed: {exc.strerror or exc})"
    try:
        s.bind((channel,))
    except OSError as exc:
        return (
            f"no usable {channel} ({exc.strerror or exc}); set it up with: modprobe vcan; "
            f"ip link add dev {channel} type vcan; ip link set up {channel}"
        )
    finally:
        s.close()
    return None
