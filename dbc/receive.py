"""The receive guard both nodes run before they decode a frame: the contract's rules for what may
arrive, checked once, in one place.

The contract is classic CAN with 11-bit identifiers and data frames. A node consumes the messages
in its table; every other identifier is someone else's traffic (``None``: ignored, counted by the
caller). A frame the node consumes that breaks the rules is rejected with a
:class:`~canrig.dbc.errors.FrameError` whose ``reason`` feeds the rejection counters: ``error_frame``,
``extended_id`` (for any identifier: the contract has none), ``remote``, ``fd``. Length and CRC are
the codec's checks (``dlc``, ``crc``), made when the payload is decoded.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Generic, TypeVar

import can

from canrig.dbc.errors import FrameError
from canrig.dbc.message_codec import MessageCodec

__all__ = ["ReceiveGuard"]

E = TypeVar("E")


class ReceiveGuard(Generic[E]):
    """Admit the frames of *table* (frame id → (codec, what the node keeps for it)).

    :param table: the messages this node consumes.
    """

    __slots__ = ("_table",)

    def __init__(self, table: Mapping[int, tuple[MessageCodec, E]]) -> None:
        self._table = dict(table)

    def admit(self, msg: can.Message) -> tuple[MessageCodec, E] | None:
        """The codec and entry of *msg*, or ``None`` for a frame this node does not consume.

        :raises FrameError: ``error_frame``, ``extended_id``, ``remote`` or ``fd``.
        """
        if msg.is_error_frame:
            raise FrameError("error_frame", "CAN error frame")
        if msg.is_extended_id:
            raise FrameError("extended_id", f"0x{msg.arbitration_id:08X} is a 29-bit id")
        found = self._table.get(msg.arbitration_id)
        if found is None:
            return None
        if msg.is_remote_frame:
            raise FrameError("remote", f"remote frame for {found[0].name}")
        if msg.is_fd:
            raise FrameError("fd", f"CAN FD frame for {found[0].name}")
        return found

    def __contains__(self, frame_id: int) -> bool:
        return frame_id in self._table
