"""Pure builders of the controller's frames (moteus style): values in, :class:`can.Message` out.

Tests assert their exact bytes. No bus here: :mod:`firmware_py.loop` sends them.
"""

from __future__ import annotations

import can

from dbc.canopen import names_for_node
from dbc.codec import get_codec

__all__ = ["CommandFrames", "make_torque_frame", "make_sync_frame"]


class CommandFrames:
    """Builders for the frames the controller sends (codecs looked up once).

    :param node_ids: drive nodes the controller commands.
    """

    def __init__(self, node_ids: tuple[int, ...]) -> None:
        codec = get_codec()
        self._sync = codec["SYNC"]
        self._nmt = codec["NMT"]
        self._hb = codec["HEARTBEAT_CONTROLLER"]
        self._torque = {n: codec[names_for_node(n)["torque_command"]] for n in node_ids}
        self._cw = {n: codec[names_for_node(n)["controlword"]] for n in node_ids}
        #: Frame ids of everything the controller sends.
        self.tx_ids = frozenset(
            [self._sync.frame_id, self._nmt.frame_id, self._hb.frame_id]
            + [c.frame_id for c in self._torque.values()] + [c.frame_id for c in self._cw.values()]
        )

    @staticmethod
    def _msg(frame_id: int, data: bytes) -> can.Message:
        return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)

    def sync(self, counter: int) -> can.Message:
        """SYNC with CiA 301 counter *counter* (1..240)."""
        c = self._sync
        return self._msg(c.frame_id, c.encode((counter,)))

    def torque(self, node: int, torque_nm: float, counter: int) -> can.Message:
        """TORQUE_COMMAND_n: *torque_nm* (quantised to 0.01 Nm) answering SYNC *counter*.

        :raises ValueError: if the torque is outside the DBC's range.
        """
        c = self._torque[node]
        return self._msg(c.frame_id, c.encode((torque_nm, counter)))

    def controlword(self, node: int, controlword: int, counter: int) -> can.Message:
        """CONTROLWORD_n (acts on receipt)."""
        c = self._cw[node]
        return self._msg(c.frame_id, c.encode((controlword, counter)))

    def nmt(self, command: int, node: int = 0) -> can.Message:
        """NMT *command* to *node* (0: all nodes)."""
        c = self._nmt
        return self._msg(c.frame_id, c.encode((command, node)))

    def heartbeat(self, nmt_state: int) -> can.Message:
        """HEARTBEAT_CONTROLLER."""
        c = self._hb
        return self._msg(c.frame_id, c.encode((nmt_state,)))


def make_torque_frame(node: int, torque_nm: float, counter: int) -> can.Message:
    """Convenience: one TORQUE_COMMAND_n frame (see :meth:`CommandFrames.torque`)."""
    return CommandFrames((node,)).torque(node, torque_nm, counter)


def make_sync_frame(counter: int) -> can.Message:
    """Convenience: one SYNC frame."""
    return CommandFrames(()).sync(counter)
