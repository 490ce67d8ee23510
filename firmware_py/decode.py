"""Decoding of the frames the controller receives: checked against the DBC, never trusted.

:meth:`FeedbackFrames.parse` raises :class:`~dbc.FrameError` (with a ``reason`` used for the
rejection counters) for anything that violates the contract; the loop counts and drops it.
"""

from __future__ import annotations

import can

from dbc.canopen import names_for_node
from dbc.codec import get_codec
from dbc.errors import FrameError

__all__ = ["FeedbackFrames", "Rx"]

#: Roles of frames the controller consumes, by DBC message role.
_ROLES = ("encoders", "joint_position", "status", "emcy", "heartbeat")


class Rx:
    """A decoded frame: *kind* (a role of :data:`_ROLES`), *node*, *values* (DBC order, no CRC),
    and *counter*: the SYNC counter it carries, or ``None`` if its DBC message has no
    ``sync_counter`` signal (e.g. a real drive's PDO mapping without one)."""

    __slots__ = ("kind", "node", "values", "name", "counter")

    def __init__(self, kind: str, node: int, values: tuple, name: str, counter: int | None = None) -> None:
        self.kind, self.node, self.values, self.name, self.counter = kind, node, values, name, counter


class FeedbackFrames:
    """Parser for frames from the drive nodes *node_ids*."""

    def __init__(self, node_ids: tuple[int, ...]) -> None:
        codec = get_codec()
        self._rx: dict[int, tuple[str, int, object, int | None]] = {}
        for n in node_ids:
            names = names_for_node(n)
            for role in _ROLES:
                mc = codec[names[role]]
                ctr = mc.signals.index("sync_counter") if "sync_counter" in mc.signals else None
                self._rx[mc.frame_id] = (role, n, mc, ctr)

    def parse(self, msg: can.Message) -> Rx | None:
        """Decode *msg*.

        :returns: ``None`` for frames that are not for the controller (its own, other nodes').
        :raises FrameError: for a frame the controller consumes that violates the contract.
        """
        if msg.is_error_frame:
            raise FrameError("error_frame", "CAN error frame")
        if msg.is_extended_id:
            raise FrameError("extended_id", f"0x{msg.arbitration_id:08X} is a 29-bit id")
        entry = self._rx.get(msg.arbitration_id)
        if entry is None:
            return None
        role, node, mc, ctr = entry
        if msg.is_remote_frame:
            raise FrameError("remote", f"remote frame for {mc.name}")
        if msg.is_fd:
            raise FrameError("fd", f"CAN FD frame for {mc.name}")
        values = mc.decode(msg.data)
        return Rx(role, node, values, mc.name, None if ctr is None else int(values[ctr]))
