"""Pure builders of the controller's frames (moteus style): values in, :class:`can.Message` out.

Tests assert their exact bytes. No bus here: :mod:`canrig.firmware_py.loop` sends them.
"""

from __future__ import annotations

from typing import Any

import can

from canrig.dbc.canopen import names_for_node
from canrig.dbc.codec import get_codec
from canrig.dbc.frame import data_frame

__all__ = ["CommandFrames", "make_sync_frame", "make_torque_frame"]


class CommandFrames:
    """Builders for the frames the controller sends (codecs looked up once).

    :param node_ids: drive nodes the controller commands.
    :param codec: the profile's codec (default: the canonical DBC's). A PDO message without a
        ``sync_counter`` signal is built without one; a torque signal in ``permille`` (profile
        ``cia402``) counts thousandths of the rated torque: *nm_per_permille* Nm each.
    """

    def __init__(self, node_ids: tuple[int, ...], codec: Any = None, nm_per_permille: float = 0.01) -> None:
        codec = codec or get_codec()
        self._sync = codec["SYNC"]
        self._sync_id = self._sync.frame_id
        self._sync_payloads: dict[int, bytes] = {}
        self._nmt = codec["NMT"]
        self._hb = codec["HEARTBEAT_CONTROLLER"]
        self._torque = {n: codec[names_for_node(n)["torque_command"]] for n in node_ids}
        self._cw = {n: codec[names_for_node(n)["controlword"]] for n in node_ids}
        # the builders pass values in these orders
        self._sync.require_signals("counter")
        self._nmt.require_signals("command", "node_id")
        self._hb.require_signals("nmt_state")
        self._counted = all("sync_counter" in c.signals for c in (*self._torque.values(), *self._cw.values()))
        for c in self._torque.values():
            c.require_signals(*(("target_torque", "sync_counter") if self._counted else ("target_torque",)))
        for c in self._cw.values():
            c.require_signals(*(("controlword", "sync_counter") if self._counted else ("controlword",)))
        units = {c.message.get_signal_by_name("target_torque").unit for c in self._torque.values()}
        self._nm_per_bit = nm_per_permille if units == {"permille"} else None
        if not self._counted:
            self.torque = self._torque_uncounted  # type: ignore[method-assign]
        #: Frame ids of everything the controller sends.
        self.tx_ids = frozenset(
            [self._sync.frame_id, self._nmt.frame_id, self._hb.frame_id]
            + [c.frame_id for c in self._torque.values()]
            + [c.frame_id for c in self._cw.values()]
            + [codec[names_for_node(n)["sdo_request"]].frame_id for n in node_ids]  # the bring-up's SDO client
        )

    _msg = staticmethod(data_frame)

    def sync(self, counter: int) -> can.Message:
        """SYNC with CiA 301 counter *counter* (1..240)."""
        payload = self._sync_payloads.get(counter)
        if payload is None:  # encoded once per counter value: a SYNC goes out every tick
            payload = self._sync_payloads[counter] = self._sync.encode((counter,))
        return data_frame(self._sync_id, payload)

    def torque(self, node: int, torque_nm: float, counter: int) -> can.Message:
        """TORQUE_COMMAND_n: *torque_nm* (quantised to 0.01 Nm) answering SYNC *counter*.

        :raises ValueError: if the torque is outside the DBC's range.
        """
        c = self._torque[node]
        return data_frame(c.frame_id, c.encode((torque_nm, counter)))

    def _torque_uncounted(self, node: int, torque_nm: float, counter: int) -> can.Message:
        """:meth:`torque` for a profile without SYNC counter (and with torques in per mille)."""
        c = self._torque[node]
        value = torque_nm / self._nm_per_bit if self._nm_per_bit else torque_nm
        return self._msg(c.frame_id, c.encode((value,)))

    def controlword(self, node: int, controlword: int, counter: int) -> can.Message:
        """CONTROLWORD_n (acts on receipt)."""
        c = self._cw[node]
        return self._msg(c.frame_id, c.encode((controlword, counter) if self._counted else (controlword,)))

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
