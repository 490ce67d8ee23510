"""Pure builders and parsers of the rig's frames (the drive side of the DBC).

Builders return :class:`can.Message` objects; parsers take one and return plain values or raise
:class:`dbc.FrameError`. No bus here: :mod:`rig_sim.service` sends and receives.
"""

from __future__ import annotations

import can

from dbc.canopen import CONTROLLER_NODE_ID, names_for_node
from dbc.codec import get_codec
from dbc.errors import FrameError

__all__ = ["RigFrames", "RxFrame"]


class RxFrame:
    """A decoded frame addressed to the rig.

    :ivar kind: ``nmt``, ``sync``, ``torque``, ``controlword`` or ``heartbeat``.
    :ivar node: drive node for ``torque``/``controlword`` (else 0).
    :ivar values: decoded signal values (DBC order, CRC excluded).
    """

    __slots__ = ("kind", "node", "values", "name")

    def __init__(self, kind: str, node: int, values: tuple, name: str) -> None:
        self.kind, self.node, self.values, self.name = kind, node, values, name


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
        rx: dict[int, tuple[str, int, object]] = {
            codec["NMT"].frame_id: ("nmt", 0, codec["NMT"]),
            codec["SYNC"].frame_id: ("sync", 0, codec["SYNC"]),
            codec["HEARTBEAT_CONTROLLER"].frame_id: ("heartbeat", CONTROLLER_NODE_ID, codec["HEARTBEAT_CONTROLLER"]),
        }
        for n in node_ids:
            tc = codec[names_for_node(n)["torque_command"]]
            cw = codec[names_for_node(n)["controlword"]]
            rx[tc.frame_id] = ("torque", n, tc)
            rx[cw.frame_id] = ("controlword", n, cw)
        self._rx = rx
        #: Frame ids of everything the rig's nodes send (to recognise our own traffic).
        self.tx_ids = frozenset(
            m.frame_id for d in (self._enc, self._jp, self._status, self._emcy, self._hb) for m in d.values()
        )

    # -- builders ---------------------------------------------------------------------------
    @staticmethod
    def _msg(codec, data: bytes) -> can.Message:
        return can.Message(arbitration_id=codec.frame_id, data=data, is_extended_id=False)

    def encoders(self, node: int, motor_counts: int, load_counts: int, counter: int) -> can.Message:
        """ENCODERS_n (TPDO1): motor and load counts sampled at SYNC *counter*."""
        c = self._enc[node]
        return self._msg(c, c.encode((motor_counts, load_counts, counter)))

    def joint_position(self, node: int, counts: int, counter: int) -> can.Message:
        """JOINT_POSITION_n (TPDO3): joint counts sampled at SYNC *counter*."""
        c = self._jp[node]
        return self._msg(c, c.encode((counts, counter)))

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

    # -- parser -----------------------------------------------------------------------------
    def parse(self, msg: can.Message) -> RxFrame | None:
        """Decode a received frame addressed to the rig.

        :returns: ``None`` for frames that are not for the rig (other nodes' traffic).
        :raises FrameError: for a frame for the rig that violates the contract.
        """
        if msg.is_error_frame:
            raise FrameError("error_frame", "CAN error frame")
        if msg.is_extended_id:
            raise FrameError("extended_id", f"0x{msg.arbitration_id:08X} is a 29-bit id")
        entry = self._rx.get(msg.arbitration_id)
        if entry is None:
            return None
        kind, node, codec = entry
        if msg.is_remote_frame:
            raise FrameError("remote", f"remote frame for {codec.name}")
        if msg.is_fd:
            raise FrameError("fd", f"CAN FD frame for {codec.name}")
        return RxFrame(kind, node, codec.decode(msg.data), codec.name)
