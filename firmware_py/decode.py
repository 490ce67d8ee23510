"""Decoding of the frames the controller receives: checked against the DBC, never trusted.

:meth:`FeedbackFrames.parse` raises :class:`~canrig.dbc.FrameError` (with a ``reason`` used for the
rejection counters) for anything that violates the contract; the loop counts and drops it.
"""

from __future__ import annotations

from typing import Any

import can

from canrig.dbc.canopen import names_for_node
from canrig.dbc.codec import get_codec
from canrig.dbc.message_codec import MessageCodec, Value
from canrig.dbc.receive import ReceiveGuard

__all__ = [
    "EMCY_DETAIL",
    "EMCY_ERROR_CODE",
    "ENCODERS_LOAD_POSITION",
    "ENCODERS_MOTOR_POSITION",
    "HEARTBEAT_NMT_STATE",
    "JOINT_POSITION",
    "STATUS_ERROR_CODE",
    "STATUS_STATUSWORD",
    "FeedbackFrames",
    "Rx",
]

#: Roles of frames the controller consumes, by DBC message role.
_ROLES = ("encoders", "joint_position", "status", "emcy", "heartbeat", "sdo_response")

# Positions of the signals the controller reads in a decoded value tuple. Every FeedbackFrames
# checks them against the DBC when it is built (MessageCodec.require_positions), so indexing
# with these names is reading by name, at no cost per frame.
#: ``ENCODERS_n.motor_position`` (counts) and ``ENCODERS_n.load_position`` (counts).
ENCODERS_MOTOR_POSITION, ENCODERS_LOAD_POSITION = 0, 1
#: ``JOINT_POSITION_n.position`` (counts).
JOINT_POSITION = 0
#: ``STATUS_n.statusword`` and ``STATUS_n.error_code``.
STATUS_STATUSWORD, STATUS_ERROR_CODE = 0, 2
#: ``EMCY_n.error_code`` and ``EMCY_n.detail``.
EMCY_ERROR_CODE, EMCY_DETAIL = 0, 3
#: ``HEARTBEAT_n.nmt_state``.
HEARTBEAT_NMT_STATE = 0

_POSITIONS: dict[str, dict[str, int]] = {
    "encoders": {"motor_position": ENCODERS_MOTOR_POSITION, "load_position": ENCODERS_LOAD_POSITION},
    "joint_position": {"position": JOINT_POSITION},
    "status": {"statusword": STATUS_STATUSWORD, "error_code": STATUS_ERROR_CODE},
    "emcy": {"error_code": EMCY_ERROR_CODE, "detail": EMCY_DETAIL},
    "heartbeat": {"nmt_state": HEARTBEAT_NMT_STATE},
    "sdo_response": {"command": 0},
}


#: A decoded frame, ``(kind, node, values, name, counter)``: *kind* (a role of :data:`_ROLES`), the
#: drive *node*, *values* (DBC order, no CRC), the DBC message *name*, and *counter*: the SYNC
#: counter it carries, or ``None`` if its DBC message has no ``sync_counter`` signal (e.g. a real
#: drive's PDO mapping without one). A plain tuple: the loop unpacks one per received frame, and a
#: tuple costs a twentieth of an object with attributes.
Rx = tuple[str, int, tuple[Value, ...], str, "int | None"]


class FeedbackFrames:
    """Parser for frames from the drive nodes *node_ids* (*codec*: the profile's, default the canonical DBC's).

    :raises ContractError: if a message the controller reads lacks a signal or has it elsewhere
        than the position constants of this module say.
    """

    def __init__(self, node_ids: tuple[int, ...], codec: Any = None) -> None:
        codec = codec or get_codec()
        table: dict[int, tuple[MessageCodec, tuple[str, int, int | None]]] = {}
        for n in node_ids:
            names = names_for_node(n)
            for role in _ROLES:
                mc = codec[names[role]]
                mc.require_positions(**_POSITIONS[role])
                ctr = mc.signals.index("sync_counter") if "sync_counter" in mc.signals else None
                table[mc.frame_id] = (mc, (role, n, ctr))
        self._table = table
        self._guard = ReceiveGuard(table)

    def feedback_codecs(self) -> list[MessageCodec]:
        """The codecs of the feedback frames (encoders, joint position) this parser decodes."""
        return [mc for mc, (role, _n, _c) in self._table.values() if role in ("encoders", "joint_position")]

    def parse(self, msg: can.Message) -> Rx | None:
        """Decode *msg*.

        :returns: ``None`` for frames that are not for the controller (its own, other nodes').
        :raises FrameError: for a frame the controller consumes that violates the contract.
        """
        found = self._guard.admit(msg)
        if found is None:
            return None
        mc, (role, node, ctr) = found
        values = mc.decode(msg.data)
        return (role, node, values, mc.name, None if ctr is None else int(values[ctr]))
