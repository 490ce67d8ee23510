"""A drive on a python-can bus, reached with canopen's own master (:class:`canopen.RemoteNode`).

``canrig drive`` is a tool, not the control loop: canopen's Notifier thread and blocking SDO calls
are exactly right here. Every failure becomes a :class:`DriveError` (exit status 2) with one line
naming the node, the object (index:sub and name), the value and the SDO abort code.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import can

from canrig.dbc.drive_od import EDS_PATH, abort_text, describe, refusal
from canrig.runtime.errors import CanrigError

__all__ = ["DriveError", "DriveLink", "open_link"]


class DriveError(CanrigError):
    """A drive refused or did not answer (or the bus could not be opened)."""

    exit_code = 2


class DriveLink:
    """SDO access to drive *node_id* on *bus* (canopen Network + RemoteNode with the drive's EDS)."""

    def __init__(self, bus: can.BusABC, node_id: int, timeout_s: float) -> None:
        import canopen

        self.node_id = node_id
        self.bus = bus
        self.network = canopen.Network(bus)
        self.network.notifier = can.Notifier(bus, self.network.listeners, 0.05)
        self.node = canopen.RemoteNode(node_id, str(EDS_PATH))
        self.network.add_node(self.node)
        self.node.sdo.RESPONSE_TIMEOUT = timeout_s
        self.od = self.node.object_dictionary

    def var(self, index: int, subindex: int) -> Any:
        """The EDS variable of ``index:subindex`` (``None`` when the EDS has none)."""
        if index not in self.od:
            return None
        obj = self.od[index]
        if hasattr(obj, "subindices"):
            return obj.subindices.get(subindex)
        return obj if subindex == 0 else None

    def read(self, index: int, subindex: int = 0) -> Any:
        """Upload and decode an object (raw bytes for an object the EDS lacks).

        :raises DriveError: on an abort or no answer.
        """
        from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

        try:
            data = self.node.sdo.upload(index, subindex)
        except SdoAbortedError as exc:
            raise DriveError(f"node {self.node_id}: {describe(index, subindex)}: {abort_text(exc.code)}") from None
        except SdoCommunicationError as exc:
            raise DriveError(f"node {self.node_id}: {describe(index, subindex)}: {exc}") from None
        var = self.var(index, subindex)
        return data if var is None else var.decode_raw(data)

    def write(self, index: int, subindex: int, value: Any) -> None:
        """Encode (by the EDS) and download *value*.

        :raises DriveError: on an abort, no answer, or a value the EDS type cannot hold.
        """
        from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

        var = self.var(index, subindex)
        if var is None:
            raise DriveError(refusal(self.node_id, index, subindex, value, "not in the drive's EDS"))
        try:
            data = var.encode_raw(value)
        except (ValueError, TypeError, OverflowError, AttributeError) as exc:
            raise DriveError(refusal(self.node_id, index, subindex, value, f"cannot encode: {exc}")) from None
        try:
            self.node.sdo.download(index, subindex, data)
        except SdoAbortedError as exc:
            raise DriveError(refusal(self.node_id, index, subindex, value, abort_text(exc.code))) from None
        except SdoCommunicationError as exc:
            raise DriveError(refusal(self.node_id, index, subindex, value, str(exc))) from None

    def nmt_state(self, timeout_s: float) -> str | None:
        """The NMT state by node guarding (CiA 301: a remote frame on 0x700 + n), or ``None``."""
        nmt = self.node.nmt
        guard = can.Message(arbitration_id=0x700 + self.node_id, is_remote_frame=True, is_extended_id=False)
        with nmt.state_update:  # canopen's NMT master notifies under this lock: no reply is missed
            nmt._state_received = None
            self.bus.send(guard)
            nmt.state_update.wait(timeout_s)
        return None if nmt._state_received is None else str(nmt.state)

    def close(self) -> None:
        """Stop the Notifier (the caller shuts the bus down)."""
        if self.network.notifier is not None:
            self.network.notifier.stop(0.5)


@contextlib.contextmanager
def open_link(bus: can.BusABC, node_id: int, timeout_s: float) -> Iterator[DriveLink]:
    """A :class:`DriveLink` that is closed, and the bus shut down, on exit."""
    link = DriveLink(bus, node_id, timeout_s)
    try:
        yield link
    finally:
        link.close()
        with contextlib.suppress(Exception):
            bus.shutdown()
