"""Pure builders and parsers of the rig's frames (the drive side of the DBC).

Builders return :class:`can.Message` objects; parsers take one and return plain values or raise
:class:`canrig.dbc.FrameError`. No bus here: :mod:`canrig.rig_sim.service` sends and receives.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import can

from canrig.dbc.canopen import CONTROLLER_NODE_ID, names_for_node
from canrig.dbc.codec import get_codec
from canrig.dbc.frame import data_frame
from canrig.dbc.message_codec import MessageCodec
from canrig.dbc.receive import ReceiveGuard

__all__ = [
    "CONTROLWORD",
    "NMT_COMMAND",
    "NMT_NODE_ID",
    "SYNC_COUNTER",
    "TORQUE_SYNC_COUNTER",
    "TORQUE_TARGET",
    "RigFrames",
    "RxFrame",
]

# Positions of the signals the rig reads in a received value tuple, checked against the DBC when a
# RigFrames is built (MessageCodec.require_positions): indexing by these names costs nothing per frame.
#: ``SYNC.counter``.
SYNC_COUNTER = 0
#: ``TORQUE_COMMAND_n.target_torque`` (Nm) and ``TORQUE_COMMAND_n.sync_counter``.
TORQUE_TARGET, TORQUE_SYNC_COUNTER = 0, 1
#: ``CONTROLWORD_n.controlword``.
CONTROLWORD = 0
#: ``NMT.command`` and ``NMT.node_id``.
NMT_COMMAND, NMT_NODE_ID = 0, 1

_POSITIONS: dict[str, dict[str, int]] = {
    "sync": {"counter": SYNC_COUNTER},
    "torque": {"target_torque": TORQUE_TARGET, "sync_counter": TORQUE_SYNC_COUNTER},
    "controlword": {"controlword": CONTROLWORD},
    "nmt": {"command": NMT_COMMAND, "node_id": NMT_NODE_ID},
    "heartbeat": {"nmt_state": 0},
    "sdo": {"command": 0},
}


#: A decoded frame addressed to the rig, ``(kind, node, values, name, entry)``: *kind* ``nmt``,
#: ``sync``, ``heartbeat``, ``sdo`` (a request to drive *node*: *values* holds the 8 data bytes) or
#: ``rpdo`` (a PDO to drive *node*, decoded by its mapping: *values* in mapping order, and *entry*
#: what the node keeps about that PDO); the drive *node* for ``sdo``/``rpdo`` (else 0); the DBC
#: message *name*. A plain tuple (the node unpacks one per received frame).
RxFrame = tuple[str, int, tuple[Any, ...], str, Any]


class RigFrames:
    """Frame builders/parsers for the rig's drive nodes (codecs looked up once).

    :param node_ids: the drive nodes this rig simulates.
    """

    def __init__(self, node_ids: tuple[int, ...]) -> None:
        codec = get_codec()
        self.node_ids = node_ids
        self._enc = {n: codec[names_for_node(n)["encoders"]] for n in node_ids}
        self._jp = {n: codec[names_for_node(n)["joint_position"]] for n in node_ids}
        self._status = {n: codec[names_for_node(n)["status"]] for n in node_ids}
        self._emcy = {n: codec[names_for_node(n)["emcy"]] for n in node_ids}
        self._hb = {n: codec[names_for_node(n)["heartbeat"]] for n in node_ids}
        rx: dict[int, tuple[MessageCodec, tuple[str, int]]] = {
            codec["NMT"].frame_id: (codec["NMT"], ("nmt", 0)),
            codec["SYNC"].frame_id: (codec["SYNC"], ("sync", 0)),
            codec["HEARTBEAT_CONTROLLER"].frame_id: (codec["HEARTBEAT_CONTROLLER"], ("heartbeat", CONTROLLER_NODE_ID)),
        }
        for n in node_ids:
            sdo = codec[names_for_node(n)["sdo_request"]]
            rx[sdo.frame_id] = (sdo, ("sdo", n))
        # the PDOs the drives receive come from their mapping records (set_rpdos), not from the DBC
        self._base_rx = rx
        self._guard: ReceiveGuard[tuple[str, int]] = ReceiveGuard(rx)
        self._names = {fid: mc.name for fid, mc in codec.by_id.items()}
        self._entries: dict[int, object] = {}
        #: The drive node each received PDO's identifier belongs to (from the mapping records).
        self.rpdo_nodes: dict[int, int] = {}
        # the builders pass values in these orders; the node reads received values at the positions below
        for n in node_ids:
            self._enc[n].require_signals("motor_position", "load_position", "sync_counter")
            self._jp[n].require_signals("position", "sync_counter")
            self._status[n].require_signals("statusword", "actual_torque", "error_code", "sync_counter")
            self._emcy[n].require_signals("error_code", "error_register", "sync_counter", "detail")
            self._hb[n].require_signals("nmt_state")
        for mc, (kind, _node) in rx.values():
            mc.require_positions(**_POSITIONS[kind])
        #: Frame ids of everything the rig's nodes send (to recognise our own traffic).
        self.tx_ids = frozenset(
            m.frame_id for d in (self._enc, self._jp, self._status, self._emcy, self._hb) for m in d.values()
        )

    # -- builders ---------------------------------------------------------------------------
    @staticmethod
    def _msg(codec: MessageCodec, data: bytes) -> can.Message:
        return data_frame(codec.frame_id, data)

    def encoders(self, node: int, motor_counts: int, load_counts: int, counter: int) -> can.Message:
        """ENCODERS_n (TPDO1): motor and load counts sampled at SYNC *counter*."""
        c = self._enc[node]
        return data_frame(c.frame_id, c.encode((motor_counts, load_counts, counter)))

    def joint_position(self, node: int, counts: int, counter: int) -> can.Message:
        """JOINT_POSITION_n (TPDO3): joint counts sampled at SYNC *counter*."""
        c = self._jp[node]
        return data_frame(c.frame_id, c.encode((counts, counter)))

    def status(self, node: int, statusword: int, torque_nm: float, error_code: int, counter: int) -> can.Message:
        """STATUS_n (TPDO2)."""
        c = self._status[node]
        return self._msg(c, c.encode((statusword, torque_nm, error_code, counter)))

    def emcy(self, node: int, error_code: int, error_register: int, counter: int, detail: int) -> can.Message:
        """EMCY_n."""
        c = self._emcy[node]
        return self._msg(c, c.encode((error_code, error_register, counter, detail)))

    def heartbeat(self, node: int, nmt_state: int) -> can.Message:
        """HEARTBEAT_n."""
        c = self._hb[node]
        return self._msg(c, c.encode((nmt_state,)))

    def set_rpdos(self, rpdos: Sequence[tuple[MessageCodec, int, object]]) -> None:
        """Receive these PDOs: ``(codec built from the mapping, node, entry)`` each; the others no
        longer (called whenever the mappings may have changed)."""
        table = dict(self._base_rx)
        self._entries = {}
        self.rpdo_nodes = {}
        for mc, node, entry in rpdos:
            table[mc.frame_id] = (mc, ("rpdo", node))
            self._entries[mc.frame_id] = entry
            self.rpdo_nodes[mc.frame_id] = node
        self._guard = ReceiveGuard(table)

    # -- parser -----------------------------------------------------------------------------
    def parse(self, msg: can.Message) -> RxFrame | None:
        """Decode a received frame addressed to the rig.

        :returns: ``None`` for frames that are not for the rig (other nodes' traffic).
        :raises FrameError: for a frame for the rig that violates the contract.
        """
        found = self._guard.admit(msg)
        if found is None:
            return None
        codec, (kind, node) = found
        if kind == "rpdo":
            fid = codec.frame_id
            return (kind, node, codec.decode(msg.data), self._names.get(fid, codec.name), self._entries[fid])
        if kind == "sync" and not msg.data:  # CiA 301: a SYNC without counter (0x1019 = 0)
            return (kind, node, (-1,), codec.name, None)
        if kind == "sdo":
            if len(msg.data) != 8:
                codec.decode(msg.data)  # raises the dlc rejection
            return (kind, node, (bytes(msg.data),), codec.name, None)
        return (kind, node, codec.decode(msg.data), codec.name, None)
